"""The battery as the log has it: a reading of 0 V, or PX4's critical warnings, while armed.

A flight's numbers mean little on a browning-out supply: PX4 then reads ``battery_status``
``voltage_v`` of (about) 0 V while armed, or raises ``warning`` to CRITICAL (2) or beyond
(EMERGENCY 3, FAILED 4). :func:`battery_state` counts both over the armed samples of a window;
``analyze`` reports it and ``trim`` refuses a hover on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadtune.ulog.px4_msgs import ARMING_STATE_ARMED
from quadtune.ulog.reader import FlightLog
from quadtune.ulog.segments import in_window, state_at

__all__ = ["BROWNOUT_V", "CRITICAL_WARNING", "BatteryState", "battery_state"]

#: A battery reading at or below this while armed is a brownout (or no voltage at all) [V].
BROWNOUT_V = 0.5
#: ``battery_status.warning`` at or above this is critical (PX4: 2 CRITICAL, 3 EMERGENCY, ...).
CRITICAL_WARNING = 2
_WARNING_NAMES = {2: "CRITICAL", 3: "EMERGENCY", 4: "FAILED", 5: "UNHEALTHY", 6: "CHARGING"}


@dataclass(frozen=True)
class BatteryState:
    """Armed ``battery_status`` samples in a window: their voltage range, how many read 0 V
    (at most BROWNOUT_V), the worst warning, and the problem in words (None: none)."""

    n_samples: int
    min_v: float
    max_v: float
    n_brownout: int
    worst_warning: int
    problem: str | None


def battery_state(log: FlightLog, window: tuple[float, float] | None = None) -> BatteryState | None:
    """The battery over the armed samples inside ``window`` (the whole log: None); None when
    the log has no ``battery_status`` or no armed sample of it there."""
    v = log.battery_v
    if v is None or len(v) == 0:
        return None
    sel = state_at(log.arming_state, v.t_s) == ARMING_STATE_ARMED
    if window is not None:
        sel &= in_window(v.t_s, window)
    if not sel.any():
        return None
    volts = np.asarray(v.values, dtype=float)[sel]
    n_low = int(np.count_nonzero(volts <= BROWNOUT_V))
    worst = 0
    w = log.battery_warning
    if w is not None and len(w):
        wsel = state_at(log.arming_state, w.t_s) == ARMING_STATE_ARMED
        if window is not None:
            wsel &= in_window(w.t_s, window)
        if wsel.any():
            worst = int(np.max(np.asarray(w.values)[wsel]))
    problems = []
    if n_low:
        problems.append(
            f"battery_status reads {BROWNOUT_V:g} V or less in {n_low} of {volts.size} armed"
            " samples (a brownout, or no voltage sensing)"
        )
    if worst >= CRITICAL_WARNING:
        name = _WARNING_NAMES.get(worst, str(worst))
        problems.append(f"battery_status.warning reaches {name} ({worst})")
    finite = volts[np.isfinite(volts)]
    lo = float(finite.min()) if finite.size else math.nan
    hi = float(finite.max()) if finite.size else math.nan
    return BatteryState(int(volts.size), lo, hi, n_low, worst, "; ".join(problems) or None)
