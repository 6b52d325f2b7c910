"""The headline again by a simulator's true position, where the log has one.

PX4 SIH and ``quadtune sitl`` log their true state as ``vehicle_local_position_groundtruth``,
in a local frame whose origin is the simulator's home; the estimator's frame
(``vehicle_local_position``) has its origin at its own ``ref_lat``/``ref_lon``, on PX4 set from a
GPS fix (0.2-0.3 m from SIH's home). The reader moves the truth into the estimator's frame by
the difference of the two origins (:attr:`~quadtune.ulog.reader.FlightLog.truth_origin_offset_m`),
so the path, given in the estimator's frame, is compared with where the vehicle really was.

Over the headline's time span, with the same definitions as the headline: against a config,
the cross-track, altitude and speed errors of the true position and velocity
(:func:`quadtune.core.metrics.tracking_errors`); against PX4's setpoint, the true position
minus the setpoint interpolated at the truth's timestamps. Samples are kept when armed,
airborne and finite, as for the estimate.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from quadtune.analysis.flown import Part, TrackingStats, interpolate_setpoint, tracking_stats
from quadtune.ulog import segments as seg
from quadtune.ulog.reader import FlightLog

__all__ = ["Truth", "truth_of_part"]


@dataclass(frozen=True)
class Truth:
    """The headline part's errors by the true position; the origin offset applied (north,
    east, down, m; down NaN: no common vertical, so no altitude error)."""

    source: str
    origin_offset_m: tuple[float, float, float]
    part: str
    t0_s: float
    t1_s: float
    tracking: TrackingStats


def _errors(
    log: FlightLog, curve: Any, movement: Any, setpoint: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    from quadtune.core.metrics import tracking_errors

    pos = log.truth_pos_ned_m
    assert pos is not None
    t = pos.t_s
    if curve is not None:
        vel = log.truth_vel_ned_m_s
        v = (
            np.column_stack([np.interp(t, vel.t_s, vel.values[:, k]) for k in range(3)])
            if vel is not None and len(vel)
            else np.zeros_like(pos.values)
        )
        te = tracking_errors(t, pos.values, v, curve, movement)
        err = np.column_stack([te.cross_track_signed_m, np.full(t.size, np.nan), te.alt_err_m])
        return t, err, np.asarray(te.speed_err_m_s, dtype=float)
    ref = interpolate_setpoint(setpoint.t_s, setpoint.values, t)
    return t, pos.values - ref, None


def truth_of_part(
    log: FlightLog, part: Part | None, curve: Any = None, movement: Any = None
) -> Truth | None:
    """The ``part``'s errors by the truth (against the config's ``curve`` and ``movement``
    when given, else PX4's setpoint); None without a truth, a part or a reference."""
    if log.truth_pos_ned_m is None or not len(log.truth_pos_ned_m) or part is None:
        return None
    if curve is None and log.setpoint_pos_ned_m is None:
        return None
    t, err, speed = _errors(log, curve, movement, log.setpoint_pos_ned_m)
    # horizontal samples count; the height is NaN where the frames have no common vertical
    finite = np.isfinite(log.truth_pos_ned_m.values[:, :2]).all(axis=1) & np.isfinite(err[:, 0])
    sel = seg.flight_mask(log, t) & finite & (t >= part.t0_s) & (t <= part.t1_s)
    if not sel.any():
        return None
    offset = log.truth_origin_offset_m or (0.0, 0.0, float("nan"))
    return Truth(
        log.truth_pos_ned_m.source,
        offset,
        part.name,
        float(t[sel][0]),
        float(t[sel][-1]),
        tracking_stats(err, speed, sel),
    )
