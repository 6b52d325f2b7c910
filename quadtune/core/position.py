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
from typing import NamedTuple

from quadtune.core.errors import TrajectoryError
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

    def set_movement_params(self, movement: Movement) -> None:
        """Change the references, direction and yaw mode."""
        self.movement = movement
        self.field = MovementField(movement)
        self.sigma = self.curve.sigma(movement.direction)
        self._yaw_fixed = math.radians(movement.yaw_deg)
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

    def get_thrust(self) -> float:
        """Total thrust reference (N)."""
        return self.output().thrust_n

    def output(self) -> PositionOutput:
        """The memoised evaluation for the latest update."""
        if self._out is None:
            self._out = self._compute()
        return self._out

    def _compute(self) -> PositionOutput:
        x, y, d = self._pos
        vx, vy, vd = self._vel
        g = self.gains
        try:
            f, fx, fy, fxx, fxy, fyy = self.curve.eval_s(x, y)
            gn = math.hypot(fx, fy)
        except (ZeroDivisionError, ValueError, OverflowError):
            gn = 0.0
        if not gn > 1e-9:
            raise TrajectoryError(
                f"trajectory: f = {self.curve.formula}: the vehicle reached x={x:.3f}, y={y:.3f} m"
                " where grad f = 0 "
                "(e.g. the centre of a squared circle); use a distance-like form such as r - R"
            )
        nx, ny = fx / gn, fy / gn
        s = self.sigma
        tx, ty = -s * ny, s * nx
        f_dot = fx * vx + fy * vy
        hvx, hvy = fxx * vx + fxy * vy, fxy * vx + fyy * vy
        vhv = vx * hvx + vy * hvy
        grad_a = -(g.alpha_f + g.k_f) * f_dot - g.alpha_f * g.k_f * f - vhv  # (1)
        nh = nx * hvx + ny * hvy
        dnx, dny = (hvx - nx * nh) / gn, (hvy - ny * nh) / gn
        dtx, dty = -s * dny, s * dnx
        z_ref, v_ref = self.field.refs_s(x, y)
        if self.movement.adaptive_speed:
            kappa = abs(level_curvature(fx, fy, fxx, fxy, fyy))
            if kappa > 0.0:
                v_ref = min(v_ref, math.sqrt(self.a_lat_max / kappa))
        speed_t = tx * vx + ty * vy
        tan_a = -g.alpha_v * (speed_t - v_ref) - (vx * dtx + vy * dty)  # (2)
        ax = nx * grad_a / gn + tx * tan_a
        ay = ny * grad_a / gn + ty * tan_a
        height, h_dot = -d, -vd
        z_err = height - z_ref
        a_up = -(g.alpha_z + g.k_z) * h_dot - g.alpha_z * g.k_z * z_err
        ad = -a_up
        yaw = self._yaw_fixed if self.movement.yaw_mode == "fixed" else math.atan2(ty, tx)
        thrust, roll, pitch, limited = self._attitude_from_accel(ax, ay, ad, yaw)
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
            limited,
        )

    def _attitude_from_accel(
        self, ax: float, ay: float, ad: float, yaw: float
    ) -> tuple[float, float, float, bool]:
        """Thrust (N) and roll/pitch (rad) for a commanded NED acceleration, with limits."""
        m = self.mass_kg
        t_n, t_e, t_d = m * ax, m * ay, m * (ad - G_M_S2)
        vertical = -t_d < self.min_vertical_n
        if vertical:
            t_d = -self.min_vertical_n
        h = math.hypot(t_n, t_e)
        h_max = -t_d * self.tan_tilt_max
        tilt = h > h_max
        if tilt:
            t_n, t_e = t_n * h_max / h, t_e * h_max / h
        u = math.sqrt(t_n * t_n + t_e * t_e + t_d * t_d)
        thrust = u > self.max_thrust_n
        t, dt = self._t_s, self._dt_s
        lim = self.limits
        for name, active in (("vertical", vertical), ("tilt", tilt), ("thrust", thrust)):
            counter = lim[name]
            if active or counter.active:
                counter.record(active, t, dt)
        wn, we, wd = -t_n / u, -t_e / u, -t_d / u
        sy, cy = math.sin(yaw), math.cos(yaw)
        roll = math.asin(max(-1.0, min(1.0, sy * wn - cy * we)))
        pitch = math.atan2(cy * wn + sy * we, wd)
        return min(u, self.max_thrust_n), roll, pitch, vertical or tilt or thrust
