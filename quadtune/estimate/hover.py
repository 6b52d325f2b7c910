"""The hover thrust of a flight log's window, as ``trim`` and ``identify`` estimate it.

The estimator itself is :func:`quadtune.estimate.trim.estimate_hover_thrust` (thrust setpoint
times the tilt factor); this module picks its samples from a loaded log.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadtune.core.errors import MissingTopicError, NoFlightError
from quadtune.estimate import trim as est_trim
from quadtune.ulog.reader import FlightLog
from quadtune.ulog.segments import in_window

__all__ = ["HOVER_PARAM", "hover_thrust_in_window", "need_samples", "px4_hover_thrust"]


def need_samples(n: int, path: Path, what: str, window: tuple[float, float]) -> None:
    """At least :data:`quadtune.estimate.stats.MIN_SAMPLES` samples of ``what`` in the window."""
    if n < est_trim.MIN_SAMPLES:
        raise NoFlightError(
            f"{path}: {what}: expected at least {est_trim.MIN_SAMPLES} samples in the window"
            f" {window[0]:.2f}-{window[1]:.2f} s, got {n}"
        )


def hover_thrust_in_window(
    log: FlightLog, window: tuple[float, float], warnings: list[str]
) -> est_trim.MeanCI | None:
    """``MPC_THR_HOVER`` over the window's thrust-setpoint samples, or None without them."""
    th = log.thrust_sp_norm
    if th is None or len(th) == 0:
        warnings.append(f"{log.path}: no thrust setpoint in the log; hover_thrust not estimated")
        return None
    sel = in_window(th.t_s, window)
    if log.q_att is None:  # run_trim checked it is there
        raise MissingTopicError(f"{log.path}: topic 'vehicle_attitude' (q) is missing")
    tilt = est_trim.tilt_factor(est_trim.hold(log.q_att.t_s, log.q_att.values, th.t_s[sel]))
    ok = np.isfinite(tilt) & np.isfinite(th.values[sel])
    if not ok.all():
        warnings.append(
            f"{log.path}: {th.source}: {int((~ok).sum())} thrust sample(s) in the window"
            " without a finite value or attitude were left out"
        )
    need_samples(int(ok.sum()), log.path, th.source, window)
    return est_trim.estimate_hover_thrust(th.values[sel][ok], tilt[ok])


#: PX4's hover-thrust parameter, compared with the measured hover thrust.
HOVER_PARAM = "MPC_THR_HOVER"


def px4_hover_thrust(
    log: FlightLog, window: tuple[float, float]
) -> tuple[float | None, float | None]:
    """The log's ``MPC_THR_HOVER``, and PX4's mean valid hover-thrust estimate in the window."""
    param = log.parameters.get(HOVER_PARAM)
    est = None
    s = log.hover_thrust_est
    if s is not None and len(s):
        v = np.asarray(s.values, dtype=float)[in_window(s.t_s, window)]
        v = v[np.isfinite(v)]
        est = float(v.mean()) if v.size else None
    return (None if param is None else float(param)), est
