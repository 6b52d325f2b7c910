"""What every loop of the simulator hands back (the compiled loop, the ideal model's loop and
the Python reference loop alike): the log at the log rate and the run's counts."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quadtune.core.limits import LimitCounter
from quadtune.sim.compiled_records import LOG, LOG_FIELDS
from quadtune.sim.plant_kernels import DIVERGED_BOX, DIVERGED_FLIP, DIVERGED_NAN

__all__ = ["LOG_FIELDS", "LoopResult", "divergence_reason", "every_steps", "log_columns"]


def every_steps(rate_hz: float, dt: float) -> int:
    """Integration steps of dt (s) per period of rate_hz (the loops' time base)."""
    return int(round(1.0 / (rate_hz * dt)))


@dataclass
class LoopResult:
    """A loop's log (keys :data:`LOG_FIELDS`, true state) and what it counted."""

    log: dict[str, np.ndarray]
    wall_s: float = 0.0
    sat_steps: int = 0
    diverged: str | None = None
    limits: dict[str, LimitCounter] = field(default_factory=dict)


def divergence_reason(code: int, bound: float) -> str | None:
    """The message of a :func:`~quadtune.sim.plant_kernels.divergence_code`."""
    if code == DIVERGED_NAN:
        return "the state became NaN"
    if code == DIVERGED_FLIP:
        return "the vehicle flipped past 90 deg of tilt"
    if code == DIVERGED_BOX:
        return f"the vehicle left the bounding box |x|, |y|, |z| <= {bound:g} m"
    return None


def log_columns(rows: list[tuple]) -> dict[str, np.ndarray]:
    """A Python loop's log rows (one value per :data:`LOG_FIELDS` each) as arrays."""
    if not rows:  # stopped before the first sample: empty columns of the usual widths
        return {k: np.zeros((0, *LOG[k].shape)) for k in LOG_FIELDS}
    cols = list(zip(*rows, strict=True))
    return {k: np.array(c, dtype=float) for k, c in zip(LOG_FIELDS, cols, strict=True)}
