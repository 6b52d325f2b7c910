"""Tracking errors against the configured path, shared by ``simulate`` and ``analyze``.

Definitions (NED input, heights positive up):

- ``cross_track_m``: exact Euclidean distance from the horizontal position (north, east) to the
  curve f = 0 (:meth:`Curve.distance_m`);
- ``cross_track_signed_m``: the same distance, signed: + outside a closed curve, + left of the
  configured direction of travel on an open one (seen from above);
- ``alt_err_m``: height - z_ref(x, y) = -z_ned - z_ref;
- ``speed_err_m_s``: tangential speed tau . v_horizontal - v_ref(x, y), with tau the unit tangent
  in the configured direction of travel (no curvature adaptation).

``rms(x) = sqrt(mean(x**2))`` over the given samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadtune.core.movement import MovementField
from quadtune.core.params import Movement
from quadtune.core.trajectory import Curve

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class TrackingErrors:
    """Per-sample errors against the path (m, m, m/s), with their time stamps (s)."""

    t_s: F64
    cross_track_m: F64
    alt_err_m: F64
    speed_err_m_s: F64
    cross_track_signed_m: F64


def tracking_errors(
    t_s: ArrayLike,
    pos_ned_m: ArrayLike,
    vel_ned_m_s: ArrayLike,
    trajectory: Curve,
    movement: Movement,
) -> TrackingErrors:
    """Cross-track, altitude and along-path speed errors at each sample."""
    pos = np.asarray(pos_ned_m, dtype=float).reshape(-1, 3)
    vel = np.asarray(vel_ned_m_s, dtype=float).reshape(-1, 3)
    field = MovementField(movement)
    z_ref, v_ref = field.refs(pos[:, 0], pos[:, 1])
    signed = signed_cross_track(trajectory, pos[:, :2], movement.direction)
    tangent = trajectory.tangent(pos[:, :2], trajectory.sigma(movement.direction))
    speed = (tangent * vel[:, :2]).sum(axis=1) if len(pos) else np.zeros(0)
    return TrackingErrors(
        t_s=np.asarray(t_s, dtype=float),
        cross_track_m=np.abs(signed),
        alt_err_m=-pos[:, 2] - z_ref,
        speed_err_m_s=speed - v_ref,
        cross_track_signed_m=signed,
    )


def signed_cross_track(curve: Curve, pos_ne_m: ArrayLike, direction: str) -> F64:
    """Distance [m] from each point (N, 2) to the curve, + outside a closed curve or + left of
    the direction of travel ``direction`` on an open one (seen from above: east right, north up).
    """
    p = np.asarray(pos_ne_m, dtype=float).reshape(-1, 2)
    if not len(p):
        return np.zeros(0)
    q = curve.project(p)
    d = p - q
    tau = curve.tangent(q, curve.sigma(direction))
    # (north, east) components: > 0 when d points to the left of tau on the map
    left = tau[:, 1] * d[:, 0] - tau[:, 0] * d[:, 1]
    side = np.where(left < 0, -1.0, 1.0)
    if curve.closed and direction == "ccw":
        side = -side  # travelling counter-clockwise, the inside is on the left
    return side * np.hypot(d[:, 0], d[:, 1])


def lap_progress_m(arc_m: ArrayLike, length_m: float, closed: bool, sign: float) -> F64:
    """Distance travelled along the curve [m] from the first sample, + in the direction of travel.

    ``arc_m`` is :meth:`Curve.arc_position_m`; on a closed curve it is unwrapped with period
    ``length_m`` (a step of more than half the length counts as the wrap), ``sign`` is
    :meth:`Curve.trace_sign`.
    """
    a = np.asarray(arc_m, dtype=float)
    if not a.size:
        return np.zeros(0)
    step = np.diff(a)
    if closed:
        step = (step + 0.5 * length_m) % length_m - 0.5 * length_m
    return sign * np.concatenate([[0.0], np.cumsum(step)])


def rms(x: ArrayLike) -> float:
    """Root mean square; NaN for no samples."""
    a = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(a * a))) if a.size else float("nan")


def window_summary(
    err: TrackingErrors, v_ref_m_s: ArrayLike, t0_s: float, t1_s: float
) -> dict[str, float | int | list[float]]:
    """The tracking numbers over ``t0_s <= t <= t1_s``: RMS and max cross-track (m), RMS
    altitude error (m), mean along-path speed (m/s) and its fraction of the reference speed.

    ``v_ref_m_s`` is the reference speed at each sample (regions may change it).
    ``speed_mean_m_s`` is the mean of ``tau . v`` (the along-path component of the horizontal
    velocity) and ``speed_frac_of_v_ref = speed_mean_m_s / mean(v_ref)``. NaN for no samples.
    """
    m = (err.t_s >= t0_s) & (err.t_s <= t1_s)
    n = int(m.sum())
    v_ref = np.broadcast_to(np.asarray(v_ref_m_s, dtype=float), err.t_s.shape)[m]
    speed = err.speed_err_m_s[m] + v_ref
    mean_speed = float(np.mean(speed)) if n else float("nan")
    mean_ref = float(np.mean(v_ref)) if n else float("nan")
    return {
        "window_s": [float(t0_s), float(t1_s)],
        "samples": n,
        "rms_xy_m": rms(err.cross_track_m[m]),
        "max_xy_m": float(np.max(err.cross_track_m[m])) if n else float("nan"),
        "rms_z_m": rms(err.alt_err_m[m]),
        "speed_mean_m_s": mean_speed,
        "speed_frac_of_v_ref": mean_speed / mean_ref if mean_ref > 0 else float("nan"),
    }
