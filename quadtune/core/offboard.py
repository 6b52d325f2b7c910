"""The position law flown through PX4's off-board attitude interface (pure math, no IO).

MAVLink has no torque setpoint, so on PX4 the law's reference roll/pitch/yaw and thrust go out
as SET_ATTITUDE_TARGET and PX4's attitude and rate loops are the inner loop. What that costs,
and what :class:`OffboardLaw` adds around :class:`~quadtune.core.position.PositionController`:

- **Inner-loop lag.** PX4's attitude loop trails the command by ~0.25 s. The state is predicted
  ``lag_s`` ahead with a constant turn rate ``omega = sigma kappa s`` (the signed curvature of
  the level curve through the vehicle times its tangential speed), so the law commands now what
  the vehicle needs when the tilt arrives. The prediction uses only the measured state and the
  curve, never the last command (a command-fed predictor feeds back on itself).
- **Drag.** ``drag_coeff_n_s_m / m * v`` is fed forward, and integral action on the speed
  error ``V`` (``ki_v``) removes what is left: without it the speed settles at
  ``alpha_v / (alpha_v + c/m)`` of ``v_ref``.
- **Hover thrust.** Thrust goes out normalised, ``hover_thrust * u / (m g)``. A wrong hover
  thrust is a constant vertical force, which integral action on ``Z`` (``ki_z``) cancels; the
  in-flight estimate is ``hover_thrust * (1 + a_int_up / g)``.
- **Cross-track bias.** Integral action on ``F`` (``ki_f``) removes what prediction leaves.
- **Velocity.** An estimator's velocity need not be the derivative of its own position: on PX4
  SIH, EKF2's velocity is 0.05-0.1 m/s off the slope of its position between 0.05 and 0.5 Hz,
  and the law's damping turns that into a position error. With ``velocity_blend_s`` > 0 the law
  flies a complementary blend (:class:`VelocityBlend`): the position's slope below ``1 / (2 pi
  velocity_blend_s)`` Hz, the estimator's velocity above.
- **Yaw** is held at the heading the vehicle has when the law engages.

Integrals stop while a limit is active (anti-windup) and each acceleration term is bounded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

from quadtune.core.frames import quat_from_euler
from quadtune.core.limits import LimitCounter
from quadtune.core.params import G_M_S2, Gains, Movement, Offboard, Scenario
from quadtune.core.position import PositionController, PositionOutput
from quadtune.core.trajectory import Curve

Vec3 = tuple[float, float, float]


def normalised_thrust(thrust_n: float, weight_n: float, hover_thrust: float) -> float:
    """PX4's normalised thrust 0..1 for ``thrust_n`` (N), linear through the hover point."""
    return min(1.0, max(0.0, hover_thrust * thrust_n / weight_n))


def turn_rate_rad_s(curve: Curve, sigma: float, x: float, y: float, vx: float, vy: float) -> float:
    """``sigma kappa s`` (rad/s, +x towards +y): the turn rate of motion along the level curve."""
    f, fx, fy, fxx, fxy, fyy = curve.eval_s(x, y)
    gn = math.hypot(fx, fy)
    if not gn > 1e-9:
        return 0.0
    kappa = (fy * fy * fxx - 2.0 * fx * fy * fxy + fx * fx * fyy) / gn**3
    speed_t = sigma * (-fy * vx + fx * vy) / gn
    return sigma * kappa * speed_t


def predict_state(
    pos_ned_m: Vec3, vel_ned_m_s: Vec3, omega_rad_s: float, lag_s: float
) -> tuple[Vec3, Vec3]:
    """Position and velocity ``lag_s`` ahead at a constant horizontal turn rate (NED, SI).

    The horizontal velocity turns by ``omega lag_s``; position integrates it exactly. The
    vertical is left as measured (the thrust path has no attitude lag).
    """
    if lag_s <= 0.0:
        return pos_ned_m, vel_ned_m_s
    x, y, d = pos_ned_m
    vx, vy, vd = vel_ned_m_s
    th = omega_rad_s * lag_s
    c, s = math.cos(th), math.sin(th)
    if abs(th) < 1e-6:
        a, b = lag_s, 0.5 * omega_rad_s * lag_s * lag_s
    else:
        a, b = s / omega_rad_s, (1.0 - c) / omega_rad_s
    px, py = x + a * vx - b * vy, y + b * vx + a * vy
    return (px, py, d), (c * vx - s * vy, s * vx + c * vy, vd)


def path_setpoint(
    curve: Curve, sigma: float, x: float, y: float, iterations: int = 4
) -> tuple[tuple[float, float], tuple[float, float]]:
    """The curve point nearest (x, y) (Newton along grad f, m) and the unit tangent there."""
    for _ in range(iterations):
        f, fx, fy = curve.eval_s(x, y)[:3]
        g2 = fx * fx + fy * fy
        if not g2 > 1e-18:
            break
        x, y = x - f * fx / g2, y - f * fy / g2
    _, fx, fy = curve.eval_s(x, y)[:3]
    gn = math.hypot(fx, fy) or 1.0
    return (x, y), (-sigma * fy / gn, sigma * fx / gn)


def lag_from_roll_gain(mc_roll_p: float | None, mc_pitch_p: float | None) -> float | None:
    """PX4's attitude P loop as a first-order lag: time constant 1 / P (s); None if unknown.

    Tilt follows its setpoint as ``d(tilt)/dt = P (tilt_sp - tilt)`` while the rate loop keeps
    up, so the lag is ``1 / MC_ROLL_P`` (0.25 s at P = 4, 0.15 s at the default 6.5).
    """
    gains = [g for g in (mc_roll_p, mc_pitch_p) if g is not None and g > 0]
    return 1.0 / (sum(gains) / len(gains)) if gains else None


#: The settle band's floor (m): an estimate better than this is judged against 5 cm.
SETTLE_BAND_FLOOR_M = 0.05
#: Settled means a mean velocity below this (m/s) over the window.
SETTLE_SPEED_M_S = 0.1


def settle_band_m(accuracy_m: float, wander_m: float) -> float:
    """The band a mean position error is judged against (m): the estimator's own reported
    1-sigma accuracy, or, where it reports none (non-finite or 0), twice the measured wander of
    the estimate over the window; at least :data:`SETTLE_BAND_FLOOR_M`."""
    noise = accuracy_m if math.isfinite(accuracy_m) and accuracy_m > 0 else 2.0 * wander_m
    return max(SETTLE_BAND_FLOOR_M, noise)


@dataclass(frozen=True)
class SettleCheck:
    """How far a window of estimate samples is from a setpoint, against its bands."""

    span_s: float
    err_h_m: float  # |mean horizontal position - setpoint|
    err_v_m: float  # |mean height - setpoint height|
    speed_m_s: float  # |mean velocity|
    band_h_m: float
    band_v_m: float

    @property
    def settled(self) -> bool:
        return (
            self.err_h_m < self.band_h_m
            and self.err_v_m < self.band_v_m
            and self.speed_m_s < SETTLE_SPEED_M_S
        )

    def describe(self) -> str:
        return (
            f"mean error {self.err_h_m:.3f} m horizontal (band {self.band_h_m:.3f} m), "
            f"{self.err_v_m:.3f} m vertical (band {self.band_v_m:.3f} m), "
            f"mean velocity {self.speed_m_s:.3f} m/s (band {SETTLE_SPEED_M_S:g} m/s) "
            f"over {self.span_s:.2f} s"
        )


def settle_check(
    samples: list[tuple[float, Vec3, Vec3]],
    target_ned_m: Vec3,
    accuracy_h_m: float,
    accuracy_v_m: float,
) -> SettleCheck:
    """Judge ``samples`` (t_s, pos_ned_m, vel_ned_m_s) against ``target_ned_m``.

    The means over the window are compared with :func:`settle_band_m` of the estimator's
    reported accuracy (horizontal, vertical) and of the window's own standard deviation, so a
    wandering estimate (EKF2 on GPS: about 0.3 m) is judged against its own noise, not 5 cm.
    """
    n = len(samples)
    if n == 0:
        nan = math.nan
        return SettleCheck(0.0, nan, nan, nan, SETTLE_BAND_FLOOR_M, SETTLE_BAND_FLOOR_M)
    xs = [p[0] for _, p, _ in samples]
    ys = [p[1] for _, p, _ in samples]
    zs = [p[2] for _, p, _ in samples]
    mx, my, mz = sum(xs) / n, sum(ys) / n, sum(zs) / n
    wander_h = math.sqrt(
        sum((x - mx) ** 2 + (y - my) ** 2 for x, y in zip(xs, ys, strict=True)) / n
    )
    wander_v = math.sqrt(sum((z - mz) ** 2 for z in zs) / n)
    # the mean velocity: a steady climb or drift shows, zero-mean estimate noise averages out
    vx, vy, vz = (sum(v[i] for _, _, v in samples) / n for i in range(3))
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    tx, ty, tz = target_ned_m
    return SettleCheck(
        span_s=samples[-1][0] - samples[0][0],
        err_h_m=math.hypot(mx - tx, my - ty),
        err_v_m=abs(mz - tz),
        speed_m_s=speed,
        band_h_m=settle_band_m(accuracy_h_m, wander_h),
        band_v_m=settle_band_m(accuracy_v_m, wander_v),
    )


@dataclass(frozen=True)
class Fence:
    """A box in x/y (m, NED) and a height band (m, positive up) the vehicle must stay inside."""

    x_m: tuple[float, float]
    y_m: tuple[float, float]
    height_m: tuple[float, float]

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> Fence:
        """``trajectory.bounds_m`` widened by ``offboard.fence_margin_m``; ``fence_height_m``."""
        x0, x1, y0, y1 = scenario.trajectory.bounds_m
        w = scenario.offboard.fence_margin_m
        return cls((x0 - w, x1 + w), (y0 - w, y1 + w), scenario.offboard.fence_height_m)

    def breach(self, pos_ned_m: Vec3) -> str | None:
        """None inside; else which side was crossed, with the position."""
        x, y, d = pos_ned_m
        h = -d
        for name, v, (lo, hi) in (
            ("x", x, self.x_m),
            ("y", y, self.y_m),
            ("height", h, self.height_m),
        ):
            if not lo <= v <= hi:
                return f"{name} = {v:.2f} m outside [{lo:g}, {hi:g}] m"
        return None

    def as_dict(self) -> dict[str, list[float]]:
        return {"x_m": list(self.x_m), "y_m": list(self.y_m), "height_m": list(self.height_m)}


class OffboardCommand(NamedTuple):
    """One off-board setpoint and what produced it."""

    q_ned_frd: tuple[float, float, float, float]
    thrust_norm: float
    law: PositionOutput
    pos_pred_ned_m: Vec3
    vel_pred_ned_m_s: Vec3
    accel_int_ned_m_s2: Vec3  # integral and feed-forward terms added to the command


class VelocityBlend:
    """Complementary velocity (NED, m/s): the estimate's velocity plus a correction ``b``
    low-passed with time constant ``tau_s`` towards the slope of the estimate's position,
    ``b += dt / (tau_s + dt) (dp/dt - v - b)``. At low frequency the result is ``dp/dt``, at
    high frequency ``v``; ``tau_s = 0`` returns ``v`` unchanged. A sample no later than the last
    one (a repeat) leaves ``b`` as it is."""

    def __init__(self, tau_s: float) -> None:
        self.tau_s = tau_s
        self.reset()

    def reset(self) -> None:
        self._prev: tuple[float, Vec3] | None = None
        self.correction_m_s: Vec3 = (0.0, 0.0, 0.0)

    def __call__(self, t_s: float, pos_ned_m: Vec3, vel_ned_m_s: Vec3) -> Vec3:
        if self.tau_s <= 0.0:
            return vel_ned_m_s
        prev = self._prev
        if prev is None or t_s > prev[0]:
            self._prev = (t_s, pos_ned_m)
        if prev is not None and t_s > prev[0]:
            dt = t_s - prev[0]
            k = dt / (self.tau_s + dt)
            self.correction_m_s = tuple(  # type: ignore[assignment]
                b + k * ((p - p0) / dt - v - b)
                for b, p, p0, v in zip(
                    self.correction_m_s, pos_ned_m, prev[1], vel_ned_m_s, strict=True
                )
            )
        b = self.correction_m_s
        return (vel_ned_m_s[0] + b[0], vel_ned_m_s[1] + b[1], vel_ned_m_s[2] + b[2])


class OffboardLaw:
    """The position law with prediction, drag feed-forward and integral action (see module)."""

    def __init__(
        self, scenario: Scenario, curve: Curve, hover_thrust: float, lag_s: float | None = None
    ) -> None:
        s = scenario
        self.scenario = s
        self.curve = curve
        self.opts: Offboard = s.offboard
        self.position = PositionController(curve, s.movement, s.gains, s.vehicle, s.controller)
        self.weight_n = s.vehicle.mass_kg * G_M_S2
        self.hover_thrust = hover_thrust
        self.limit_stop_s = s.offboard.limit_stop_s
        self.lag_s = s.offboard.lag_s if s.offboard.lag_s is not None else (lag_s or 0.0)
        self._since: dict[str, float | None] = {"tilt": None, "thrust": None}
        self.velocity = VelocityBlend(s.offboard.velocity_blend_s)
        self.reset()

    def reset(self) -> None:
        """Zero the integrals and the limit counters and timers (at each engagement)."""
        self.int_f = self.int_z = self.int_v = 0.0
        self._since = dict.fromkeys(self._since, None)
        for name in self.position.limits:
            self.position.limits[name] = LimitCounter(name)
        self._tangent = (1.0, 0.0)
        self._normal = (0.0, 1.0)
        self._last_t: float | None = None
        self._tilt_prev: tuple[float, float] | None = None
        self._tilt_rate = (0.0, 0.0)
        self.velocity.reset()

    def engage(self, yaw_rad: float) -> None:
        """Hold ``yaw_rad`` (the heading at engagement) and start the integrals from zero."""
        mv = replace(self.position.movement, yaw_mode="fixed", yaw_deg=math.degrees(yaw_rad))
        self.position.set_movement_params(mv)
        self.reset()

    def set_gains(self, gains: Gains) -> None:
        self.position.set_algorithm_params(gains, self.scenario.controller)

    def set_movement(self, movement: Movement) -> None:
        """New references/direction; the held yaw is kept."""
        old = self.position.movement
        self.position.set_movement_params(replace(movement, yaw_mode="fixed", yaw_deg=old.yaw_deg))

    def _extra_accel(self, vel_ned_m_s: Vec3) -> Vec3:
        o, m = self.opts, self.scenario.vehicle.mass_kg
        lim = o.integral_limit_m_s2
        a_n = _clip(-o.ki_f * self.int_f, lim)
        a_t = _clip(-o.ki_v * self.int_v, lim)
        a_up = _clip(-o.ki_z * self.int_z, lim)
        c = o.drag_coeff_n_s_m / m
        (tx, ty), (nx, ny) = self._tangent, self._normal
        vx, vy, vd = vel_ned_m_s
        return (
            nx * a_n + tx * a_t + c * vx,
            ny * a_n + ty * a_t + c * vy,
            -a_up + c * vd,
        )

    def step(self, t_s: float, pos_ned_m: Vec3, vel_ned_m_s: Vec3) -> OffboardCommand:
        """The setpoint for a position sample at ``t_s`` (s, any monotonic clock)."""
        dt = 0.0 if self._last_t is None else min(max(t_s - self._last_t, 0.0), 0.1)
        self._last_t = t_s
        vel_ned_m_s = self.velocity(t_s, pos_ned_m, vel_ned_m_s)
        pc = self.position
        x, y, _ = pos_ned_m
        omega = turn_rate_rad_s(self.curve, pc.sigma, x, y, vel_ned_m_s[0], vel_ned_m_s[1])
        pos_p, vel_p = predict_state(pos_ned_m, vel_ned_m_s, omega, self.lag_s)
        extra = self._extra_accel(vel_p)
        pc.set_accel_offset(extra)
        pc.update(pos_p, vel_p, t_s, dt)
        out = pc.output()
        tx, ty = out.tangent_ne
        self._tangent = (tx, ty)
        self._normal = (pc.sigma * ty, -pc.sigma * tx)  # grad f / |grad f|
        if not out.limited:
            self.int_f += out.f * dt
            self.int_z += out.z_err_m * dt
            self.int_v += out.v_err_m_s * dt
        for name in self._since:
            active = pc.limits[name].active
            since = self._since[name]
            self._since[name] = (since if since is not None else t_s) if active else None
        roll, pitch = self._lead(out.roll_ref_rad, out.pitch_ref_rad, dt)
        q = quat_from_euler((roll, pitch, out.yaw_ref_rad))
        thr = normalised_thrust(out.thrust_n, self.weight_n, self.hover_thrust)
        qt = (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
        return OffboardCommand(qt, thr, out, pos_p, vel_p, extra)

    def _lead(self, roll_rad: float, pitch_rad: float, dt: float) -> tuple[float, float]:
        """Lead on the tilt sent: ``theta + lead_s * d theta / dt`` with the derivative low-passed
        by ``lead_filter_s``, so PX4's first-order attitude response (time constant about
        1 / MC_ROLL_P) gives back about ``theta``. ``lead_s = 0`` sends ``theta`` unchanged."""
        lead, tf = self.opts.lead_s, self.opts.lead_filter_s
        prev = self._tilt_prev
        self._tilt_prev = (roll_rad, pitch_rad)
        if lead <= 0.0 or prev is None or dt <= 0.0:
            return roll_rad, pitch_rad
        k = dt / (tf + dt)
        rates = tuple(
            d + k * ((now - before) / dt - d)
            for d, now, before in zip(self._tilt_rate, (roll_rad, pitch_rad), prev, strict=True)
        )
        self._tilt_rate = (rates[0], rates[1])
        cap = math.radians(self.scenario.controller.tilt_max_deg)
        return (
            _clip(roll_rad + lead * rates[0], cap),
            _clip(pitch_rad + lead * rates[1], cap),
        )

    def limit_held(self, t_s: float) -> tuple[str, float] | None:
        """(name, seconds) of a tilt or thrust limit active continuously >= ``limit_stop_s``."""
        for name, since in self._since.items():
            if since is not None and t_s - since >= self.limit_stop_s:
                return name, t_s - since
        return None

    def hover_thrust_estimate(self) -> float:
        """The hover thrust the vertical integral implies: ``hover (1 + a_int_up / g)``."""
        a_up = _clip(-self.opts.ki_z * self.int_z, self.opts.integral_limit_m_s2)
        return self.hover_thrust * (1.0 + a_up / G_M_S2)


def _clip(v: float, lim: float) -> float:
    return lim if v > lim else (-lim if v < -lim else v)
