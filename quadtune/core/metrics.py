"""Tracking errors against the configured path, shared by ``simulate`` and ``analyze``.

Definitions (NED input, heights positive up):

- ``cross_track_m``: exact Euclidean distance from the horizontal position (north, east) to the
  curve f = 0 (:meth:`Curve.distance_m`);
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
    cross = trajectory.distance_m(pos[:, :2]) if len(pos) else np.zeros(0)
    tangent = trajectory.tangent(pos[:, :2], trajectory.sigma(movement.direction))
    speed = (tangent * vel[:, :2]).sum(axis=1) if len(pos) else np.zeros(0)
    return TrackingErrors(
        t_s=np.asarray(t_s, dtype=float),
        cross_track_m=cross,
        alt_err_m=-pos[:, 2] - z_ref,
        speed_err_m_s=speed - v_ref,
    )


def rms(x: ArrayLike) -> float:
    """Root mean square; NaN for no samples."""
    a = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(a * a))) if a.size else float("nan")
