"""Whole controllers: the thesis's TrajectoryController and the SE(3) geometric baseline.

Both share one interface, so the simulator (and a PX4 adapter) can fly either:

    linear_update(pos_ned_m, vel_ned_m_s, t_s)
    angular_update(q_ned_frd, omega_frd_rad_s)
    get_controls() -> (u_x, u_y, u_z, u_thrust)   # N m (FRD), N

and ``reference()`` gives the last attitude reference (roll, pitch, yaw) for logging.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from quadtune.core.attitude import AttitudeController
from quadtune.core.frames import dcm_from_quat, euler_from_quat, euler_from_quat_s, quat_from_dcm
from quadtune.core.limits import LimitCounter
from quadtune.core.params import G_M_S2, Scenario
from quadtune.core.position import PositionController
from quadtune.core.refderiv import predict_motion, thrust_motion
from quadtune.core.trajectory import Curve, level_curvature

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


class Controller(Protocol):
    """What the simulator needs from a controller."""

    limits: dict[str, LimitCounter]

    def linear_update(self, pos_ned_m: Vec3, vel_ned_m_s: Vec3, t_s: float) -> None: ...
    def angular_update(self, q_ned_frd: Quat, omega_frd_rad_s: Vec3) -> None: ...
    def get_controls(self) -> tuple[float, float, float, float]: ...
    def reference(self) -> Vec3: ...


class TrajectoryController:
    """PositionController + AttitudeController, as in thesis 3.2.3."""

    def __init__(self, scenario: Scenario, curve: Curve, control_period_s: float) -> None:
        s = scenario
        self.position = PositionController(curve, s.movement, s.gains, s.vehicle, s.controller)
        self.attitude = AttitudeController(s.vehicle, s.gains, s.controller, s.trim)
        self.dt_s = control_period_s
        self.limits = self.position.limits
        self.analytic = s.controller.ref_derivatives == "analytic"
        self.delay_s = s.controller.position_delay_s
        self.mass_kg = s.vehicle.mass_kg
        self._thrust_n = s.vehicle.mass_kg * G_M_S2
        self._q: Quat = (1.0, 0.0, 0.0, 0.0)
        self._omega: Vec3 = (0.0, 0.0, 0.0)
        self._t_s = 0.0

    def linear_update(self, pos_ned_m: Vec3, vel_ned_m_s: Vec3, t_s: float) -> None:
        """New position and velocity (NED); with ``controller.position_delay_s`` they are first
        predicted forward by that age, with the acceleration of the latest attitude and thrust."""
        self._t_s = t_s
        if self.delay_s > 0.0:
            acc, _ = thrust_motion(self._q, self._omega, self._thrust_n, 0.0, self.mass_kg)
            pos_ned_m, vel_ned_m_s = predict_motion(pos_ned_m, vel_ned_m_s, acc, self.delay_s)
        self.position.update(pos_ned_m, vel_ned_m_s, t_s, self.dt_s)

    def angular_update(self, q_ned_frd: Quat, omega_frd_rad_s: Vec3) -> None:
        """New attitude quaternion and body rates."""
        self._q, self._omega = q_ned_frd, omega_frd_rad_s
        self.attitude.update(euler_from_quat_s(*q_ned_frd), omega_frd_rad_s)

    def get_controls(self) -> tuple[float, float, float, float]:
        """(u_x, u_y, u_z) N m in FRD and total thrust u (N)."""
        o = self.position.output()
        derivs = None
        if self.analytic:
            derivs = self.position.reference_derivatives(self._q, self._omega)
        self.attitude.set_reference(
            (o.roll_ref_rad, o.pitch_ref_rad, o.yaw_ref_rad), self.dt_s, derivs
        )
        ux, uy, uz = self.attitude.get_u_values()
        self._thrust_n = o.thrust_n
        return ux, uy, uz, o.thrust_n

    def reference(self) -> Vec3:
        """Reference (roll, pitch, yaw) in rad."""
        return self.position.get_ref_angles()


class Se3Controller:
    """Lee, Leok & McClamroch (2010) geometric tracking on SE(3), following the same curve.

    The reference point is the curve point one Newton step from the vehicle, moving at v_ref
    along the tangent, with the curve's centripetal acceleration; yaw as configured.
    """

    def __init__(self, scenario: Scenario, curve: Curve, control_period_s: float) -> None:
        s = scenario
        self.curve = curve
        self.m = s.vehicle.mass_kg
        self.inertia = np.array(s.vehicle.inertia_kg_m2)
        g = s.controller.se3
        self.kx = np.array(g.k_x) * self.m
        self.kv = np.array(g.k_v) * self.m
        self.kr = np.array(g.k_r)
        self.kw = np.array(g.k_omega)
        self.trim = np.array(s.trim.torque_frd_nm)
        self.position = PositionController(curve, s.movement, s.gains, s.vehicle, s.controller)
        self.movement = s.movement
        self.max_thrust_n = 4.0 * s.vehicle.motor_max_thrust_n
        self.tan_tilt = math.tan(math.radians(s.controller.tilt_max_deg))
        self.min_vertical_n = s.controller.min_vertical_thrust_fraction * self.m * G_M_S2
        self.limits = {n: LimitCounter(n) for n in ("tilt", "thrust", "vertical")}
        self.dt_s = control_period_s
        self._pos = np.zeros(3)
        self._vel = np.zeros(3)
        self._R = np.eye(3)
        self._omega = np.zeros(3)
        self._t_s = 0.0
        self._ref: Vec3 = (0.0, 0.0, 0.0)

    def linear_update(self, pos_ned_m: Vec3, vel_ned_m_s: Vec3, t_s: float) -> None:
        self._pos = np.array(pos_ned_m)
        self._vel = np.array(vel_ned_m_s)
        self._t_s = t_s
        self.position.update(pos_ned_m, vel_ned_m_s, t_s, 0.0)

    def angular_update(self, q_ned_frd: Quat, omega_frd_rad_s: Vec3) -> None:
        self._R = dcm_from_quat(np.array(q_ned_frd))
        self._omega = np.array(omega_frd_rad_s)

    def _path_reference(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        x, y = float(self._pos[0]), float(self._pos[1])
        f, fx, fy, fxx, fxy, fyy = self.curve.eval_s(x, y)
        g2 = fx * fx + fy * fy
        qx, qy = x - f * fx / g2, y - f * fy / g2
        f, fx, fy, fxx, fxy, fyy = self.curve.eval_s(qx, qy)
        gn = math.sqrt(fx * fx + fy * fy)
        sig = self.position.sigma
        tx, ty = -sig * fy / gn, sig * fx / gn
        z_ref, v_ref = self.position.field.refs_s(qx, qy)
        kappa_signed = level_curvature(fx, fy, fxx, fxy, fyy)
        # centripetal acceleration points against grad f where the level set bends away from it
        nx, ny = fx / gn, fy / gn
        acc = -kappa_signed * v_ref * v_ref
        x_d = np.array([qx, qy, -z_ref])
        v_d = np.array([tx * v_ref, ty * v_ref, 0.0])
        a_d = np.array([nx * acc, ny * acc, 0.0])
        yaw = math.radians(self.movement.yaw_deg)
        if self.movement.yaw_mode == "tangent":
            yaw = math.atan2(ty, tx)
        return x_d, v_d, a_d, yaw

    def get_controls(self) -> tuple[float, float, float, float]:
        x_d, v_d, a_d, yaw = self._path_reference()
        e3 = np.array([0.0, 0.0, 1.0])
        a_vec = -self.kx * (self._pos - x_d) - self.kv * (self._vel - v_d) - self.m * G_M_S2 * e3
        a_vec = a_vec + self.m * a_d
        a_vec = self._limit(a_vec)
        b3 = -a_vec / np.linalg.norm(a_vec)
        b1c = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        b2 = np.cross(b3, b1c)
        b2 /= np.linalg.norm(b2)
        r_d = np.column_stack([np.cross(b2, b3), b2, b3])
        R = self._R
        thrust = float(-a_vec @ (R @ e3))
        e_rm = 0.5 * (r_d.T @ R - R.T @ r_d)
        e_r = np.array([e_rm[2, 1], e_rm[0, 2], e_rm[1, 0]])
        w = self._omega
        torque = -self.kr * e_r - self.kw * w + np.cross(w, self.inertia * w) + self.trim
        roll, pitch, yaw_d = euler_from_quat(quat_from_dcm(r_d))
        self._ref = (float(roll), float(pitch), float(yaw_d))
        thrust = min(max(thrust, 0.0), self.max_thrust_n)
        return float(torque[0]), float(torque[1]), float(torque[2]), thrust

    def _limit(self, a_vec: np.ndarray) -> np.ndarray:
        t, dt = self._t_s, self.dt_s
        vertical = a_vec[2] > -self.min_vertical_n
        if vertical:
            a_vec[2] = -self.min_vertical_n
        h = math.hypot(a_vec[0], a_vec[1])
        h_max = -a_vec[2] * self.tan_tilt
        tilt = h > h_max
        if tilt:
            a_vec[:2] *= h_max / h
        self.limits["vertical"].record(bool(vertical), t, dt)
        self.limits["tilt"].record(bool(tilt), t, dt)
        self.limits["thrust"].record(bool(np.linalg.norm(a_vec) > self.max_thrust_n), t, dt)
        return a_vec

    def reference(self) -> Vec3:
        return self._ref


def build_controller(scenario: Scenario, curve: Curve, control_period_s: float) -> Controller:
    """The controller the scenario selects (``controller.type``)."""
    if scenario.controller.type == "se3":
        return Se3Controller(scenario, curve, control_period_s)
    return TrajectoryController(scenario, curve, control_period_s)
