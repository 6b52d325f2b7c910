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

from quadtune.core import se3
from quadtune.core.attitude import AttitudeController
from quadtune.core.frames import euler_from_quat_s
from quadtune.core.lawparams import VehicleLimits
from quadtune.core.limits import LimitCounter
from quadtune.core.params import G_M_S2, Scenario
from quadtune.core.position import PositionController
from quadtune.core.refderiv import predict_motion, thrust_motion
from quadtune.core.trajectory import Curve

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
    along the tangent, with the curve's centripetal acceleration; yaw as configured. The math
    of a step is in :mod:`quadtune.core.se3`.
    """

    def __init__(self, scenario: Scenario, curve: Curve, control_period_s: float) -> None:
        s = scenario
        self.curve = curve
        self.m = s.vehicle.mass_kg
        self.inertia = s.vehicle.inertia_kg_m2
        g = s.controller.se3
        self.kx: Vec3 = (g.k_x[0] * self.m, g.k_x[1] * self.m, g.k_x[2] * self.m)
        self.kv: Vec3 = (g.k_v[0] * self.m, g.k_v[1] * self.m, g.k_v[2] * self.m)
        self.kr, self.kw = g.k_r, g.k_omega
        self.trim = s.trim.torque_frd_nm
        self.position = PositionController(curve, s.movement, s.gains, s.vehicle, s.controller)
        self.movement = s.movement
        self.max_thrust_n = 4.0 * s.vehicle.motor_max_thrust_n
        self.tan_tilt = math.tan(math.radians(s.controller.tilt_max_deg))
        self.min_vertical_n = s.controller.min_vertical_thrust_fraction * self.m * G_M_S2
        self.limits = {n: LimitCounter(n) for n in ("tilt", "thrust", "vertical")}
        self.dt_s = control_period_s
        self._pos: Vec3 = (0.0, 0.0, 0.0)
        self._vel: Vec3 = (0.0, 0.0, 0.0)
        self._q: Quat = (1.0, 0.0, 0.0, 0.0)
        self._omega: Vec3 = (0.0, 0.0, 0.0)
        self._t_s = 0.0
        self._ref: Vec3 = (0.0, 0.0, 0.0)

    def linear_update(self, pos_ned_m: Vec3, vel_ned_m_s: Vec3, t_s: float) -> None:
        self._pos, self._vel = pos_ned_m, vel_ned_m_s
        self._t_s = t_s
        self.position.update(pos_ned_m, vel_ned_m_s, t_s, 0.0)

    def angular_update(self, q_ned_frd: Quat, omega_frd_rad_s: Vec3) -> None:
        self._q, self._omega = q_ned_frd, omega_frd_rad_s

    def vehicle_limits(self) -> VehicleLimits:
        """The mass and limits of :func:`se3.force_command`."""
        return VehicleLimits(
            mass_kg=self.m,
            min_vertical_n=self.min_vertical_n,
            tan_tilt_max=self.tan_tilt,
            max_thrust_n=self.max_thrust_n,
        )

    def get_controls(self) -> tuple[float, float, float, float]:
        x, y = self._pos[0], self._pos[1]
        f, fx, fy, _, _, _ = self.curve.eval_s(x, y)
        qx, qy = se3.path_foot(x, y, f, fx, fy)
        _, fx, fy, fxx, fxy, fyy = self.curve.eval_s(qx, qy)
        z_ref, v_ref = self.position.field.refs_s(qx, qy)
        tangent = self.movement.yaw_mode == "tangent"
        x_d, v_d, a_d, yaw = se3.path_reference(
            qx, qy, fx, fy, fxx, fxy, fyy, z_ref, v_ref, self.position.sigma, tangent,
            math.radians(self.movement.yaw_deg),
        )  # fmt: skip
        a_vec, vertical, tilt, over = se3.force_command(
            self._pos, self._vel, x_d, v_d, a_d, self.kx, self.kv, self.vehicle_limits()
        )
        t, dt = self._t_s, self.dt_s
        self.limits["vertical"].record(vertical, t, dt)
        self.limits["tilt"].record(tilt, t, dt)
        self.limits["thrust"].record(over, t, dt)
        tx, ty, tz, thrust, roll, pitch, yaw_d = se3.attitude_command(
            a_vec, yaw, self._q, self._omega, self.kr, self.kw, self.inertia, self.trim,
            self.max_thrust_n,
        )  # fmt: skip
        self._ref = (roll, pitch, yaw_d)
        return tx, ty, tz, thrust

    def reference(self) -> Vec3:
        return self._ref


def build_controller(scenario: Scenario, curve: Curve, control_period_s: float) -> Controller:
    """The controller the scenario selects (``controller.type``)."""
    if scenario.controller.type == "se3":
        return Se3Controller(scenario, curve, control_period_s)
    return TrajectoryController(scenario, curve, control_period_s)
