"""PX4's multicopter position and velocity controller (``PositionControl``, ``ControlMath``).

Per control step (NED, SI; NaN in a setpoint means "not given", as in PX4):

1. position P: ``v_sp = v_ff + MPC_XY_P / MPC_Z_P * (p_sp - p)``, horizontal speed limited with
   priority to the position term (``constrainXY``), vertical within the up/down limits;
2. velocity PID: ``a_sp = a_ff + P (v_sp - v) + I - D a`` (``MPC_*_VEL_*_ACC``);
3. acceleration to thrust: body z along ``(-a_x, -a_y, g)`` within the tilt limit, collective
   ``(a_z * h / g - h) / cos(tilt)`` with ``h = MPC_THR_HOVER``; vertical thrust has priority
   and the horizontal part keeps ``MPC_THR_XY_MARG``;
4. anti-windup: vertical when the thrust is at its limit, tracking in the horizontal;
5. thrust vector and yaw to an attitude setpoint (``bodyzToAttitude``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from quadtune.core import frames
from quadtune.core.params import G_M_S2, Px4

F64 = np.ndarray
NAN3 = np.full(3, np.nan)


@dataclass(frozen=True)
class Setpoint:
    """A trajectory setpoint (NED, SI); NaN components are not given (PX4 semantics)."""

    pos_ned_m: F64 = field(default_factory=lambda: NAN3.copy())
    vel_ned_m_s: F64 = field(default_factory=lambda: NAN3.copy())
    acc_ned_m_s2: F64 = field(default_factory=lambda: NAN3.copy())
    yaw_rad: float = math.nan
    yawspeed_rad_s: float = math.nan


def constrain_xy(v0: F64, v1: F64, vmax: float) -> F64:
    """``v0 + v1`` limited to ``vmax`` in norm, keeping as much of ``v0`` as fits (PX4)."""
    total = v0 + v1
    if float(np.linalg.norm(total)) <= vmax:
        return total
    n0 = float(np.linalg.norm(v0))
    if n0 >= vmax:
        return v0 / n0 * vmax
    if float(np.linalg.norm(v1)) < 1e-3:
        return total
    # the largest s in [0, 1] with |v0 + s v1| = vmax
    a, b, c = float(v1 @ v1), 2.0 * float(v0 @ v1), float(v0 @ v0) - vmax * vmax
    s = (-b + math.sqrt(max(0.0, b * b - 4.0 * a * c))) / (2.0 * a)
    return v0 + s * v1


def limit_tilt(body_unit: F64, max_angle_rad: float) -> F64:
    """``body_unit`` tilted from world up (0, 0, 1) by at most ``max_angle_rad``."""
    world = np.array([0.0, 0.0, 1.0])
    dot = float(body_unit @ world)
    angle = min(math.acos(max(-1.0, min(1.0, dot))), max_angle_rad)
    rej = body_unit - dot * world
    if float(rej @ rej) < 1e-12:
        rej = np.array([1.0, 0.0, 0.0])
    return math.cos(angle) * world + math.sin(angle) * rej / float(np.linalg.norm(rej))


def attitude_from_thrust(thr_sp: F64, yaw_rad: float) -> tuple[F64, float]:
    """(q_d NED-FRD, normalised collective thrust >= 0) for a thrust vector (NED, normalised)."""
    body_z = -thr_sp
    if float(body_z @ body_z) < 1e-12:
        body_z = np.array([0.0, 0.0, 1.0])
    body_z = body_z / float(np.linalg.norm(body_z))
    y_c = np.array([-math.sin(yaw_rad), math.cos(yaw_rad), 0.0])
    body_x = np.cross(y_c, body_z)
    if body_z[2] < 0.0:
        body_x = -body_x
    if abs(body_z[2]) < 1e-6:
        body_x = np.array([0.0, 0.0, 1.0])
    body_x = body_x / float(np.linalg.norm(body_x))
    body_y = np.cross(body_z, body_x)
    r = np.column_stack([body_x, body_y, body_z])
    return frames.quat_from_dcm(r), float(np.linalg.norm(thr_sp))


def _nan_add(a: F64, b: F64) -> F64:
    """PX4's addIfNotNan per axis: a + b; b where a is NaN; a where b is NaN."""
    return np.where(np.isfinite(a), np.where(np.isfinite(b), a + b, a), b)


class PositionControl:
    """The cascaded position/velocity controller; :meth:`update` gives a thrust vector."""

    def __init__(self, p: Px4) -> None:
        self.p = p
        self.gain_pos = np.array([p.MPC_XY_P, p.MPC_XY_P, p.MPC_Z_P])
        self.gain_vel_p = np.array([p.MPC_XY_VEL_P_ACC, p.MPC_XY_VEL_P_ACC, p.MPC_Z_VEL_P_ACC])
        self.gain_vel_i = np.array([p.MPC_XY_VEL_I_ACC, p.MPC_XY_VEL_I_ACC, p.MPC_Z_VEL_I_ACC])
        self.gain_vel_d = np.array([p.MPC_XY_VEL_D_ACC, p.MPC_XY_VEL_D_ACC, p.MPC_Z_VEL_D_ACC])
        self.hover = p.MPC_THR_HOVER
        self.tilt_max_rad = math.radians(p.MPC_TILTMAX_AIR)
        self.vel_int = np.zeros(3)
        self.vel_sp = np.zeros(3)
        self.acc_sp = np.zeros(3)

    def reset_integral(self) -> None:
        self.vel_int[:] = 0.0

    def update(
        self, pos: F64, vel: F64, acc: F64, sp: Setpoint, dt_s: float, vel_up_max_m_s: float,
        integrate: bool = True,
    ) -> F64:  # fmt: skip
        """Thrust setpoint (NED, normalised: -hover at rest) for state and setpoint."""
        p = self.p
        vel_sp_pos = (sp.pos_ned_m - pos) * self.gain_pos
        vel_sp = _nan_add(sp.vel_ned_m_s.copy(), vel_sp_pos)
        vel_sp_pos = np.nan_to_num(vel_sp_pos)
        vel_sp = np.where(np.isfinite(vel_sp), vel_sp, 0.0)
        vel_sp[:2] = constrain_xy(vel_sp_pos[:2], (vel_sp - vel_sp_pos)[:2], p.MPC_XY_VEL_MAX)
        vel_sp[2] = min(max(vel_sp[2], -vel_up_max_m_s), p.MPC_Z_VEL_MAX_DN)
        self.vel_sp = vel_sp
        err = vel_sp - vel
        acc_pid = err * self.gain_vel_p + self.vel_int - acc * self.gain_vel_d
        acc_sp = _nan_add(sp.acc_ned_m_s2.copy(), acc_pid)
        thr = self._thrust(acc_sp)
        # vertical anti-windup: stop integrating into a saturated thrust
        if (thr[2] >= -p.MPC_THR_MIN and err[2] >= 0.0) or (
            thr[2] <= -p.MPC_THR_MAX and err[2] <= 0.0
        ):
            err[2] = 0.0
        thr = self._prioritise(thr)
        produced_xy = thr[:2] * (G_M_S2 / self.hover)
        if float(acc_sp[:2] @ acc_sp[:2]) > float(produced_xy @ produced_xy):
            err[:2] -= (2.0 / self.gain_vel_p[0]) * (acc_sp[:2] - produced_xy)
        if integrate:
            self.vel_int += err * self.gain_vel_i * dt_s
        self.acc_sp = acc_sp
        return thr

    def _thrust(self, acc_sp: F64) -> F64:
        body_z = np.array([-acc_sp[0], -acc_sp[1], G_M_S2])
        body_z = limit_tilt(body_z / float(np.linalg.norm(body_z)), self.tilt_max_rad)
        collective = acc_sp[2] * (self.hover / G_M_S2) - self.hover
        collective = min(collective / float(body_z[2]), -self.p.MPC_THR_MIN)
        return body_z * collective

    def _prioritise(self, thr: F64) -> F64:
        """Vertical thrust first, with a horizontal margin; then what is left horizontally."""
        tmax = self.p.MPC_THR_MAX
        xy = thr[:2].copy()
        xy_norm = float(np.linalg.norm(xy))
        margin = min(xy_norm, self.p.MPC_THR_XY_MARG * tmax)
        thr = thr.copy()
        thr[2] = max(thr[2], -math.sqrt(max(0.0, tmax * tmax - margin * margin)))
        xy_max_sq = tmax * tmax - thr[2] * thr[2]
        xy_max = math.sqrt(xy_max_sq) if xy_max_sq > 0.0 else 0.0
        if xy_norm > xy_max:
            thr[:2] = xy / xy_norm * xy_max
        return thr
