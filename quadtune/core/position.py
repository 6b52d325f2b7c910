"""The structural-synthesis position controller, in NED (docs/control-law.md section 3).

Given the horizontal position and velocity, it imposes ``S' = -alpha S`` on

    S_f = F' + k_f F      (F = f(x, y), across the path)
    S_z = Z' + k_z Z      (Z = height - z_ref)
    S_v = V = s - v_ref   (s = tangential speed, regular at hover)

and turns the commanded acceleration into the total thrust (N) and reference Euler angles (rad).
The limits a real vehicle needs (vertical thrust floor, tilt cap, motor thrust cap) are applied
last and counted, since the guaranteed transient no longer holds while one is active.

As in the thesis, outputs are computed lazily and memoised: ``update`` invalidates them, the
first ``get_*`` after it recomputes.
"""

from __future__ import annotations

import math
from typing import NamedTuple, cast

from quadtune.core import refderiv
from quadtune.core.errors import TrajectoryError
from quadtune.core.lawparams import LawGains, LawRefs, PositionLaw, VehicleLimits, YawMode
from quadtune.core.limits import LimitCounter
from quadtune.core.movement import MovementField
from quadtune.core.params import G_M_S2, Controller, Gains, Movement, Vehicle
from quadtune.core.trajectory import Curve, level_curvature


class PositionOutput(NamedTuple):
    """One evaluation of the position law (NED, SI)."""

    thrust_n: float
    roll_ref_rad: float
    pitch_ref_rad: float
    yaw_ref_rad: float
    accel_cmd_ned_m_s2: tuple[float, float, float]
    f: float  # F = f(x, y)
    f_dot: float
    z_err_m: float  # Z = height - z_ref
    v_err_m_s: float  # V = s - v_ref (v_ref after curvature adaptation)
    v_ref_m_s: float
    tangent_ne: tuple[float, float]
    limited: bool


class PositionController:
    """PositionController of the thesis: update(pos, vel) -> get_ref_angles(), get_thrust()."""

    def __init__(
        self,
        curve: Curve,
        movement: Movement,
        gains: Gains,
        vehicle: Vehicle,
        controller: Controller,
    ) -> None:
        self.curve = curve
        self.mass_kg = vehicle.mass_kg
        self.max_thrust_n = 4.0 * vehicle.motor_max_thrust_n
        self.set_movement_params(movement)
        self.set_algorithm_params(gains, controller)
        self.limits = {n: LimitCounter(n) for n in ("tilt", "thrust", "vertical")}
        self._pos = (0.0, 0.0, 0.0)
        self._vel = (0.0, 0.0, 0.0)
        self._t_s = 0.0
        self._dt_s = 0.0
        self._out: PositionOutput | None = None
        self._extra_ned_m_s2 = (0.0, 0.0, 0.0)

    def set_accel_offset(self, accel_ned_m_s2: tuple[float, float, float]) -> None:
        """An acceleration (NED, m/s^2) added to the law's command before the limits.

        Off-board flight puts drag feed-forward and integral action here; zero by default.
        """
        self._extra_ned_m_s2 = accel_ned_m_s2
        self._out = None

    def set_movement_params(self, movement: Movement) -> None:
        """Change the references, direction and yaw mode."""
        self.movement = movement
        self.field = MovementField(movement)
        self.sigma = self.curve.sigma(movement.direction)
        self.yaw_fixed_rad = math.radians(movement.yaw_deg)
        self._out = None

    def set_algorithm_params(self, gains: Gains, controller: Controller) -> None:
        """Change the gains and limits."""
        self.gains = gains
        self.tan_tilt_max = math.tan(math.radians(controller.tilt_max_deg))
        self.min_vertical_n = controller.min_vertical_thrust_fraction * self.mass_kg * G_M_S2
        self.a_lat_max = self.movement.lateral_accel_fraction * G_M_S2 * self.tan_tilt_max
        self._out = None

    def update(
        self,
        pos_ned_m: tuple[float, float, float],
        vel_ned_m_s: tuple[float, float, float],
        t_s: float = 0.0,
        dt_s: float = 0.0,
    ) -> None:
        """New measurement; dt_s is the control period the limit counters accumulate."""
        self._pos = pos_ned_m
        self._vel = vel_ned_m_s
        self._t_s = t_s
        self._dt_s = dt_s
        self._out = None

    def get_ref_angles(self) -> tuple[float, float, float]:
        """(roll, pitch, yaw) references in rad."""
        o = self.output()
        return o.roll_ref_rad, o.pitch_ref_rad, o.yaw_ref_rad

    def law_arguments(
        self,
    ) -> tuple[refderiv.Derivs4, LawRefs, LawGains, VehicleLimits, YawMode]:
        """The arguments :mod:`quadtune.core.refderiv` takes for the latest update:
        (4th-order derivatives of f, refs, gains, vehicle, yaw)."""
        x, y, _ = self._pos
        z_ref, v_ref = self.field.refs_s(x, y)
        a_lat = self.a_lat_max if self.movement.adaptive_speed else 0.0
        return (
            cast(refderiv.Derivs4, self.curve.derivatives4_s(x, y)),
            LawRefs(z_ref, v_ref, self.sigma, a_lat),
            self.law_gains(),
            self.attitude_limits(),
            self.yaw_mode(),
        )

    def reference_derivatives(
        self,
        q_ned_frd: tuple[float, float, float, float] | None = None,
        omega_frd_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> tuple[float, float, float, float, float, float]:
        """(roll', pitch', yaw', roll'', pitch'', yaw'') of the references (rad/s, rad/s^2) for
        the latest update, analytic (:mod:`quadtune.core.refderiv`): along the motion the
        vehicle's attitude and rates give with the commanded thrust, or, without an attitude,
        along the motion that flies the law exactly."""
        d, refs, gains, vehicle, yaw = self.law_arguments()
        pos, vel = self._pos, self._vel
        if q_ned_frd is None:
            acc, jerk = refderiv.commanded_motion(d, pos, vel, refs, gains, vehicle)
        else:
            thrust = self.output().thrust_n
            acc, _ = refderiv.thrust_motion(q_ned_frd, omega_frd_rad_s, thrust, 0.0, self.mass_kg)
            rate = refderiv.thrust_rate(d, pos, vel, acc, refs, gains, vehicle)
            acc, jerk = refderiv.thrust_motion(
                q_ned_frd, omega_frd_rad_s, thrust, rate, self.mass_kg
            )
        return refderiv.reference_angle_derivatives(
            d, pos, vel, acc, jerk, refs, gains, vehicle, yaw
        )

    def get_thrust(self) -> float:
        """Total thrust reference (N)."""
        return self.output().thrust_n

    def output(self) -> PositionOutput:
        """The memoised evaluation for the latest update."""
        if self._out is None:
            self._out = self._compute()
        return self._out

    def law_gains(self) -> LawGains:
        """The law's gains, from the scenario's ``gains``."""
        g = self.gains
        return LawGains(
            k_f=g.k_f, alpha_f=g.alpha_f, alpha_v=g.alpha_v, k_z=g.k_z, alpha_z=g.alpha_z
        )

    def law(self) -> PositionLaw:
        """The gains and options of :func:`structural_accel`."""
        return PositionLaw(
            gains=self.law_gains(),
            sigma=self.sigma,
            adaptive_speed=self.movement.adaptive_speed,
            a_lat_max_m_s2=self.a_lat_max,
        )

    def attitude_limits(self) -> VehicleLimits:
        """The mass and limits of :func:`attitude_from_accel`."""
        return VehicleLimits(
            mass_kg=self.mass_kg,
            min_vertical_n=self.min_vertical_n,
            tan_tilt_max=self.tan_tilt_max,
            max_thrust_n=self.max_thrust_n,
        )

    def yaw_mode(self) -> YawMode:
        """The yaw reference: along the tangent, or fixed at :attr:`yaw_fixed_rad`."""
        return YawMode(tangent=self.movement.yaw_mode == "tangent", fixed_rad=self.yaw_fixed_rad)

    def _compute(self) -> PositionOutput:
        x, y, d = self._pos
        vx, vy, vd = self._vel
        try:
            f, fx, fy, fxx, fxy, fyy = self.curve.eval_s(x, y)
            gn = math.hypot(fx, fy)
        except (ZeroDivisionError, ValueError, OverflowError):
            gn = 0.0
        if not gradient_usable(gn):
            raise grad_error(x, y)
        z_ref, v_ref = self.field.refs_s(x, y)
        law = self.law()
        ax, ay, ad, tx, ty, f_dot, z_err, speed_t, v_ref = structural_accel(
            x, y, d, vx, vy, vd, f, fx, fy, fxx, fxy, fyy, gn, z_ref, v_ref, law
        )
        ex, ey, ez = self._extra_ned_m_s2
        ax, ay, ad = ax + ex, ay + ey, ad + ez
        yaw = self.yaw_fixed_rad if self.movement.yaw_mode == "fixed" else math.atan2(ty, tx)
        thrust, roll, pitch, vertical, tilt, over = attitude_from_accel(
            ax, ay, ad, yaw, self.attitude_limits()
        )
        t, dt = self._t_s, self._dt_s
        lim = self.limits
        for name, active in (("vertical", vertical), ("tilt", tilt), ("thrust", over)):
            counter = lim[name]
            if active or counter.active:
                counter.record(active, t, dt)
        return PositionOutput(
            thrust,
            roll,
            pitch,
            yaw,
            (ax, ay, ad),
            f,
            f_dot,
            z_err,
            speed_t - v_ref,
            v_ref,
            (tx, ty),
            vertical or tilt or over,
        )


def gradient_usable(gn: float) -> bool:
    """Whether |grad f| (at the vehicle) is large enough for the law to divide by it."""
    return gn > 1e-9


def grad_error(x: float, y: float) -> TrajectoryError:
    """The error of reaching a point where grad f = 0."""
    return TrajectoryError(
        f"trajectory: the vehicle reached x={x:.3f}, y={y:.3f} m where grad f = 0 "
        "(e.g. the centre of a squared circle); use a distance-like form such as r - R"
    )


def structural_accel(
    x: float,
    y: float,
    d: float,
    vx: float,
    vy: float,
    vd: float,
    f: float,
    fx: float,
    fy: float,
    fxx: float,
    fxy: float,
    fyy: float,
    gn: float,
    z_ref: float,
    v_ref: float,
    law: PositionLaw,
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """The structural law's NED acceleration command (m/s^2), plain float code.

    Inputs: position (m) and velocity (m/s) in NED, f and its derivatives at (x, y), gn =
    |grad f| > 0, the references there; ``law`` from :meth:`PositionController.law`. Returns
    (a_n, a_e, a_d, tangent_n, tangent_e, F', Z, tangential speed, v_ref after adaptation).
    """
    g = law.gains
    k_f, alpha_f, alpha_v, k_z, alpha_z = g.k_f, g.alpha_f, g.alpha_v, g.k_z, g.alpha_z
    s = law.sigma
    nx, ny = fx / gn, fy / gn
    tx, ty = -s * ny, s * nx
    f_dot = fx * vx + fy * vy
    hvx, hvy = fxx * vx + fxy * vy, fxy * vx + fyy * vy
    vhv = vx * hvx + vy * hvy
    grad_a = -(alpha_f + k_f) * f_dot - alpha_f * k_f * f - vhv  # (1)
    nh = nx * hvx + ny * hvy
    dnx, dny = (hvx - nx * nh) / gn, (hvy - ny * nh) / gn
    dtx, dty = -s * dny, s * dnx
    if law.adaptive_speed:
        kappa = abs(level_curvature(fx, fy, fxx, fxy, fyy))
        if kappa > 0.0:
            v_ref = min(v_ref, math.sqrt(law.a_lat_max_m_s2 / kappa))
    speed_t = tx * vx + ty * vy
    tan_a = -alpha_v * (speed_t - v_ref) - (vx * dtx + vy * dty)  # (2)
    ax = nx * grad_a / gn + tx * tan_a
    ay = ny * grad_a / gn + ty * tan_a
    height, h_dot = -d, -vd
    z_err = height - z_ref
    a_up = -(alpha_z + k_z) * h_dot - alpha_z * k_z * z_err
    return ax, ay, -a_up, tx, ty, f_dot, z_err, speed_t, v_ref


def attitude_from_accel(
    ax: float, ay: float, ad: float, yaw: float, lim: VehicleLimits
) -> tuple[float, float, float, bool, bool, bool]:
    """Thrust (N) and roll/pitch (rad) for a commanded NED acceleration (m/s^2), with limits.

    ``lim`` from :meth:`PositionController.attitude_limits`. Returns (thrust, roll, pitch, and
    whether the vertical floor, the tilt cap and the thrust cap were active). Plain float code.
    """
    m, min_vertical_n = lim.mass_kg, lim.min_vertical_n
    tan_tilt_max, max_thrust_n = lim.tan_tilt_max, lim.max_thrust_n
    t_n, t_e, t_d = m * ax, m * ay, m * (ad - G_M_S2)
    vertical = -t_d < min_vertical_n
    if vertical:
        t_d = -min_vertical_n
    h = math.hypot(t_n, t_e)
    h_max = -t_d * tan_tilt_max
    tilt = h > h_max
    if tilt:
        t_n, t_e = t_n * h_max / h, t_e * h_max / h
    u = math.sqrt(t_n * t_n + t_e * t_e + t_d * t_d)
    over = u > max_thrust_n
    wn, we, wd = -t_n / u, -t_e / u, -t_d / u
    sy, cy = math.sin(yaw), math.cos(yaw)
    roll = math.asin(max(-1.0, min(1.0, sy * wn - cy * we)))
    pitch = math.atan2(cy * wn + sy * we, wd)
    return min(u, max_thrust_n), roll, pitch, vertical, tilt, over
