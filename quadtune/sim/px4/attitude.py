"""PX4's multicopter attitude and rate controllers (``AttitudeControl``, ``RateControl``).

Attitude (PX4 ``AttitudeControl::update``): the desired attitude is first reduced to the
roll/pitch part that tilts the body z axis onto the desired one; the yaw part is mixed back
in with weight ``MC_YAW_WEIGHT``; the rate setpoint is ``2 * imag(q^-1 q_d) * P`` (the yaw gain
divided by the weight), plus the yaw-rate feed-forward, clipped to the rate limits.

Rates (PX4 ``RateControl::update``): ``torque = P e + I + -D d(omega)/dt`` per axis in
normalised torque units (1 = the allocator's full torque), the integrator frozen while landed,
faded for errors near 400 deg/s and clipped to ``MC_*_INT_LIM``.
"""

from __future__ import annotations

import math

import numpy as np

from quadtune.core import frames
from quadtune.core.params import Px4

F64 = np.ndarray


def quat_between(src: F64, dst: F64) -> F64:
    """The shortest rotation taking unit vector ``src`` to ``dst`` (PX4's Quaternion(src, dst))."""
    cr = np.cross(src, dst)
    dt = float(src @ dst)
    if float(np.linalg.norm(cr)) < 1e-5 and dt < 0.0:  # 180 deg: any perpendicular axis
        a = np.abs(src)
        axis = np.array([1.0, 0.0, 0.0]) if a[0] < a[1] else np.array([0.0, 1.0, 0.0])
        if a[2] < min(a[0], a[1]):
            axis = np.array([0.0, 0.0, 1.0])
        cr = np.cross(src, axis)
        q = np.array([0.0, *cr])
    else:
        q = np.array([dt + math.sqrt(float(src @ src) * float(dst @ dst)), *cr])
    return q / float(np.linalg.norm(q))


def dcm_z(q: F64) -> F64:
    """The body z axis in the world frame: the third column of R(q)."""
    w, x, y, z = q
    return np.array([2.0 * (w * y + x * z), 2.0 * (y * z - w * x), w * w - x * x - y * y + z * z])


def _mul(a: F64, b: F64) -> F64:
    """Hamilton product of two scalar-first quaternions."""
    return np.array(frames.quat_multiply_s(tuple(a), tuple(b)))


def _inv(q: F64) -> F64:
    """Inverse of a unit quaternion (its conjugate)."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


def canonical(q: F64) -> F64:
    """The quaternion with w >= 0 (same rotation)."""
    return -q if q[0] < 0.0 else q


class AttitudeControl:
    """Quaternion attitude P loop: attitude setpoint -> body-rate setpoint (FRD, rad/s)."""

    def __init__(self, p: Px4) -> None:
        self.yaw_w = min(1.0, max(0.0, p.MC_YAW_WEIGHT))
        yaw_p = p.MC_YAW_P / self.yaw_w if self.yaw_w > 1e-4 else p.MC_YAW_P
        self.gain = np.array([p.MC_ROLL_P, p.MC_PITCH_P, yaw_p])
        self.rate_limit_rad_s = np.radians(
            [p.MC_ROLLRATE_MAX, p.MC_PITCHRATE_MAX, p.MC_YAWRATE_MAX]
        )

    def update(self, q: F64, q_sp: F64, yawspeed_sp_rad_s: float = math.nan) -> F64:
        """Body-rate setpoint (FRD, rad/s) for attitude ``q`` and setpoint ``q_sp`` (NED-FRD)."""
        e_z, e_z_d = dcm_z(q), dcm_z(q_sp)
        qd_red = quat_between(e_z, e_z_d)
        if abs(qd_red[1]) > 1.0 - 1e-5 or abs(qd_red[2]) > 1.0 - 1e-5:
            qd_red = q_sp  # tilted by 180 deg: the reduced attitude is meaningless
        else:
            qd_red = _mul(qd_red, q)
        q_mix = canonical(_mul(_inv(qd_red), q_sp))
        w = min(1.0, max(-1.0, float(q_mix[0])))
        zq = min(1.0, max(-1.0, float(q_mix[3])))
        yaw_part = np.array(
            [math.cos(self.yaw_w * math.acos(w)), 0.0, 0.0, math.sin(self.yaw_w * math.asin(zq))]
        )
        qd = _mul(qd_red, yaw_part)
        qe = canonical(_mul(_inv(q), qd))
        rate_sp = 2.0 * qe[1:] * self.gain
        if math.isfinite(yawspeed_sp_rad_s):  # world yaw rate expressed in the body frame
            rate_sp = rate_sp + dcm_z(_inv(q)) * yawspeed_sp_rad_s
        return np.clip(rate_sp, -self.rate_limit_rad_s, self.rate_limit_rad_s)


class RateControl:
    """Rate PID: body-rate setpoint -> normalised torque setpoint (FRD, -1..1)."""

    def __init__(self, p: Px4) -> None:
        self.kp = np.array([p.MC_ROLLRATE_P, p.MC_PITCHRATE_P, p.MC_YAWRATE_P])
        self.ki = np.array([p.MC_ROLLRATE_I, p.MC_PITCHRATE_I, p.MC_YAWRATE_I])
        self.kd = np.array([p.MC_ROLLRATE_D, p.MC_PITCHRATE_D, p.MC_YAWRATE_D])
        self.int_lim = np.array([p.MC_RR_INT_LIM, p.MC_PR_INT_LIM, p.MC_YR_INT_LIM])
        self.integral = np.zeros(3)
        self.saturated_pos = np.zeros(3, dtype=bool)
        self.saturated_neg = np.zeros(3, dtype=bool)

    def reset(self) -> None:
        self.integral[:] = 0.0

    def update(
        self, omega_frd_rad_s: F64, rate_sp_frd_rad_s: F64, accel_frd_rad_s2: F64, dt_s: float,
        landed: bool,
    ) -> F64:  # fmt: skip
        """Normalised torque (FRD); the integrator advances only while airborne."""
        err = rate_sp_frd_rad_s - omega_frd_rad_s
        torque = self.kp * err + self.integral - self.kd * accel_frd_rad_s2
        if not landed:
            self._integrate(err, dt_s)
        return torque

    def _integrate(self, err: F64, dt_s: float) -> None:
        e = err.copy()
        e[self.saturated_pos & (e > 0.0)] = 0.0  # the allocator could not give more: hold
        e[self.saturated_neg & (e < 0.0)] = 0.0
        fade = np.maximum(0.0, 1.0 - (e / math.radians(400.0)) ** 2)
        self.integral = np.clip(
            self.integral + fade * self.ki * e * dt_s, -self.int_lim, self.int_lim
        )

    def set_saturation(self, torque_norm: F64, saturated: bool) -> None:
        """Tell the integrator the mixer could not deliver ``torque_norm`` (PX4's feedback)."""
        self.saturated_pos = (torque_norm > 0.0) & saturated
        self.saturated_neg = (torque_norm < 0.0) & saturated
