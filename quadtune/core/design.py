"""Gains and limits from requirements: time-scale separation, budgets along the curve, speed.

The design rules (every factor is a field of :class:`DesignRules`):

- **Time-scale separation.** The attitude loop's poles ``k = alpha = p_att`` (a double pole, the
  ``alpha = k`` closed form) are as fast as the hardware allows: ``p_att <= 1 / (motor_factor
  tau_motor)`` and ``p_att <= control_rate / rate_factor`` (also the attitude sensor's rate).
  The position loop is slower by ``separation``: its poles ``p_pos <= p_att / separation``.
  With PX4's attitude response known (``offboard.attitude_time_constant_s`` plus
  ``attitude_dead_time_s``, identified from its log by ``quadtune identify``; else
  ``offboard.lag_s`` when set) that inner loop bounds the attitude pole too: ``p_att <= 1 /
  lag``. Flown through PX4 (``quadtune fly``), the position pole is bounded instead by the path
  loop's phase margin through that loop (:mod:`quadtune.core.offboard_loop`, the caller).
- **Position and speed gains from a settle time S.** ``k_f = alpha_f = k_z = alpha_z = x / S``
  where ``(1 + x) e^{-x} = settle_fraction`` (the ``alpha = k`` closed form from rest, solved by
  the caller), and ``alpha_v = ln(1 / settle_fraction) / S``.
- **Budgets along the whole curve at v_ref** (the vehicle on the path at its reference speed and
  height; ratios <= 1 are feasible):

  - ``tilt``: the horizontal acceleration ``a_h = |(v^2 kappa, c v)|`` against ``tilt_margin g
    tan(tilt_max)``, where ``c v`` (``c = drag_coeff_n_s_m / m``, the vehicle's linear drag,
    ``disturbances.wind``) is what holds the speed against the drag, along the path;
  - ``thrust``: ``m sqrt(g^2 + a_h^2)`` against ``thrust_margin 4 F_max``;
  - ``torque``: the motor thrust differential for the reference angular accelerations
    (:mod:`quadtune.core.refderiv`, exact) plus ``noise_sigmas`` standard deviations of the
    torque noise, against ``torque_margin`` of the headroom ``min(u/4, F_max - u/4)``;
  - ``tracking``: the steady cross-track error, the inner loop's lag at the path's turn rate
    ``omega = v kappa`` (:func:`lag_cross_track_m`) and the position noise
    (:func:`noise_cross_track_m`) in quadrature, against ``tolerance_m``.

The speed envelope (the largest feasible v_ref and the constraint that binds) is a root of the
largest ratio; the caller finds it (scipy lives outside core).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from quadtune.core.movement import region_index_s
from quadtune.core.params import G_M_S2, Gains, Scenario
from quadtune.core.position import PositionController
from quadtune.core.trajectory import Curve

F64 = NDArray[np.float64]
BUDGETS = ("tilt", "thrust", "torque", "tracking")


@dataclass(frozen=True)
class DesignRules:
    """The stated factors and margins of the design (dimensionless unless a unit is named)."""

    motor_factor: float = 3.0  # attitude poles at most 1 / (3 tau_motor)
    rate_factor: float = 10.0  # attitude poles at most a tenth of the control/sensor rate (1/s)
    separation: float = 3.0  # position poles at most the attitude pole / 3
    settle_fraction: float = 0.05  # settled: within 5 % of the initial deviation
    tilt_margin: float = 0.85  # the path may use 85 % of g tan(tilt_max); the rest corrects
    thrust_margin: float = 0.85
    torque_margin: float = 0.5  # half the motor headroom for the references and noise
    noise_sigmas: float = 3.0
    tolerance_m: float = 0.02  # predicted steady cross-track error allowed (m)
    phase_margin_deg: float = 30.0  # flown through PX4: the path loop keeps this phase margin


@dataclass(frozen=True)
class PoleLimits:
    """Upper bounds on the attitude pole (1/s), each with its reason."""

    motors_1_s: float
    control_rate_1_s: float
    attitude_sensor_1_s: float
    inner_loop_1_s: float = math.inf  # 1 / PX4's attitude lag (inf without one)

    def binding(self) -> tuple[str, float]:
        """(name, value) of the smallest bound."""
        items = {
            "motors": self.motors_1_s,
            "control_rate": self.control_rate_1_s,
            "attitude_sensor": self.attitude_sensor_1_s,
            "inner_loop": self.inner_loop_1_s,
        }
        name = min(items, key=lambda k: items[k])
        return name, items[name]


def pole_limits(scenario: Scenario, rules: DesignRules) -> PoleLimits:
    """Attitude pole bounds from the motor time constant, control rate, attitude sensor and
    the inner loop's lag (PX4's identified attitude response, else ``offboard.lag_s``)."""
    tau = scenario.vehicle.motor_time_constant_s
    motors = 1.0 / (rules.motor_factor * tau) if tau > 0 else math.inf
    control = scenario.simulation.control_rate_hz / rules.rate_factor
    att = scenario.sensors.attitude
    sensor = att.rate_hz / rules.rate_factor
    if att.delay_s > 0:
        sensor = min(sensor, 1.0 / (rules.motor_factor * att.delay_s))
    o = scenario.offboard
    lag = o.lag_s
    if o.attitude_time_constant_s is not None:  # PX4's measured response (identify)
        lag = o.attitude_time_constant_s + o.attitude_dead_time_s
    inner = 1.0 / lag if lag is not None and lag > 0 else math.inf
    return PoleLimits(motors, control, sensor, inner)


def position_delay_s(scenario: Scenario) -> float:
    """The mean age of a position sample (s): the sensor's delay plus half its period."""
    ps = scenario.sensors.position
    return ps.delay_s + 0.5 / ps.rate_hz


def gains_from_poles(p_att: float, p_pos: float, speed_pole: float) -> Gains:
    """Gains with double poles (alpha = k) for the attitude and the path/altitude loops."""
    return Gains(
        k_f=p_pos,
        k_z=p_pos,
        alpha_f=p_pos,
        alpha_z=p_pos,
        alpha_v=speed_pole,
        k_roll=p_att,
        k_pitch=p_att,
        k_yaw=p_att,
        alpha_roll=p_att,
        alpha_pitch=p_att,
        alpha_yaw=p_att,
    )


# --- the curve at speed ----------------------------------------------------------------------


@dataclass(frozen=True)
class PathSamples:
    """Points (N, 2) along the path, its curvature (1/m) and the region index (-1: default)."""

    points_m: F64
    kappa_1_m: F64
    region: NDArray[np.int64]


def path_samples(curve: Curve, scenario: Scenario, n: int = 400) -> PathSamples:
    """About ``n`` points evenly spaced in arc length along the traced path."""
    pts = curve.points_m
    seg = np.hypot(*np.diff(pts, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    target = np.linspace(0.0, s[-1], n, endpoint=not curve.closed)
    idx = np.clip(np.searchsorted(s, target), 0, len(pts) - 1)
    p = pts[idx]
    regions = scenario.movement.regions
    region = np.array([region_index_s(regions, float(x), float(y)) for x, y in p], dtype=np.int64)
    return PathSamples(p, curve.curvature(p[:, 0], p[:, 1]), region)


def region_speeds(scenario: Scenario) -> list[tuple[str, float]]:
    """(name, v_ref) of the default and every region that sets its own speed."""
    m = scenario.movement
    out = [("default", m.v_ref_m_s)]
    for i, r in enumerate(m.regions):
        if r.v_ref_m_s is not None:
            out.append((f"regions[{i}]", r.v_ref_m_s))
    return out


# --- the inner loop's lag --------------------------------------------------------------------


def attitude_response(scenario: Scenario, gains: Gains, omega_rad_s: F64) -> F64:
    """Complex eta/eta_ref of the attitude loop with analytic reference derivatives at omega:
    ``P / (s^2 (1 + tau s) e^{s D} + (k + alpha) s + k alpha)``, ``P = s^2 + (k+alpha) s + k
    alpha``; tau the motor lag, D half the control period plus the attitude sensor's delay."""
    k, a = gains.k_roll, gains.alpha_roll
    tau = scenario.vehicle.motor_time_constant_s
    d = 0.5 / scenario.simulation.control_rate_hz + scenario.sensors.attitude.delay_s
    s = 1j * np.asarray(omega_rad_s, dtype=float)
    p = s * s + (k + a) * s + k * a
    return np.asarray(p / (s * s * (1 + tau * s) * np.exp(s * d) + (k + a) * s + k * a))


def lag_cross_track_m(
    scenario: Scenario, gains: Gains, v_m_s: F64, kappa_1_m: F64, delay_comp_s: float
) -> F64:
    """Predicted steady cross-track error (m) on a curve of curvature kappa at speed v.

    On the path the reference acceleration ``v^2 kappa`` turns at ``omega = v kappa``. The inner
    loop delivers ``G(j omega)`` of it, G the attitude response times ``e^{-j omega T}`` for the
    position delay left uncompensated (T = mean sample age - ``position_delay_s``); the missing
    ``|1 - G| v^2 kappa`` is held off by the path loop's stiffness ``k_f alpha_f``.
    """
    v = np.asarray(v_m_s, dtype=float)
    kap = np.asarray(kappa_1_m, dtype=float)
    omega = v * kap
    left = max(position_delay_s(scenario) - delay_comp_s, 0.0)
    g = attitude_response(scenario, gains, omega) * np.exp(-1j * omega * left)
    return np.asarray(np.abs(1.0 - g) * v * v * kap / (gains.k_f * gains.alpha_f))


def noise_cross_track_m(scenario: Scenario, gains: Gains) -> float:
    """RMS cross-track error (m) from the position sensor's white noise through the path loop.

    The law sees F + n_p and F' + n_v, so ``F'' + (k + alpha) F' + k alpha F = -(k alpha n_p +
    (k + alpha) n_v)``. Noise held at the sensor rate r has the two-sided density sigma^2 / r;
    the integrals of |H|^2 over frequency are ``k alpha / (2 (k + alpha))`` for n_p and
    ``(k + alpha) / (2 k alpha)`` for n_v. F is the signed distance for a distance-like f.
    """
    ps = scenario.sensors.position
    k, a = gains.k_f, gains.alpha_f
    var = (ps.pos_noise_std_m**2 * k * a / (2 * (k + a))
           + ps.vel_noise_std_m_s**2 * (k + a) / (2 * k * a)) / ps.rate_hz  # fmt: skip
    return math.sqrt(var)


# --- budgets ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Budget:
    """One budget at its worst point along the curve: value, limit (same unit), ratio, where."""

    name: str
    value: float
    limit: float
    unit: str
    ratio: float
    where_m: tuple[float, float]


def torque_noise_std_nm(scenario: Scenario, gains: Gains) -> tuple[float, float, float]:
    """Torque command noise (N m, 1 sigma per control step, FRD) from the sensors' white noise
    through the gains, with analytic reference derivatives (independent terms, RSS):

    - attitude sensor: ``k alpha sigma_angle`` and ``(k + alpha) sigma_rate``;
    - position sensor through the reference angle ``~ a / g``: ``sqrt((k_f alpha_f sigma_p)^2 +
      ((k_f + alpha_f) sigma_v)^2) / g`` times ``k alpha``;
    - through the reference rate (``k_f alpha_f sigma_v / g`` and ``(k_f + alpha_f)
      sigma_angle``) times ``k + alpha``, and the reference acceleration ``(k_f + alpha_f)
      sigma_rate``.
    """
    ps, at = scenario.sensors.position, scenario.sensors.attitude
    sa = math.radians(at.angle_noise_std_deg)
    sr = math.radians(at.rate_noise_std_deg_s)
    kf, af = gains.k_f, gains.alpha_f
    ref = math.hypot(kf * af * ps.pos_noise_std_m, (kf + af) * ps.vel_noise_std_m_s) / G_M_S2
    ref_rate = math.hypot(kf * af * ps.vel_noise_std_m_s / G_M_S2, (kf + af) * sa)
    ref_acc = (kf + af) * sr
    out = []
    ks = (gains.k_roll, gains.k_pitch, gains.k_yaw)
    als = (gains.alpha_roll, gains.alpha_pitch, gains.alpha_yaw)
    for axis, inertia in enumerate(scenario.vehicle.inertia_kg_m2):
        k, a = ks[axis], als[axis]
        own = math.hypot(k * a * sa, (k + a) * sr)
        if axis == 2:  # yaw: the fixed or tangent reference barely sees position noise
            out.append(inertia * own)
            continue
        out.append(
            inertia
            * math.sqrt(own**2 + (k * a * ref) ** 2 + ((k + a) * ref_rate) ** 2 + ref_acc**2)
        )
    return out[0], out[1], out[2]


def reference_torques(
    scenario: Scenario, curve: Curve, gains: Gains, samples: PathSamples, v_m_s: F64
) -> tuple[F64, F64]:
    """Torques (N, 3) the reference angular accelerations need on the path at speed v (flown
    at the reference height there), and the total thrust (N,) there, from the law and
    :mod:`quadtune.core.refderiv`."""
    from dataclasses import replace

    from quadtune.core.movement import MovementField

    m = scenario.movement
    ixx, iyy, izz = scenario.vehicle.inertia_kg_m2
    field = MovementField(m)
    tq = np.zeros((len(v_m_s), 3))
    thrust = np.zeros(len(v_m_s))
    controllers: dict[float, PositionController] = {}
    for i, ((x, y), v) in enumerate(zip(samples.points_m, v_m_s, strict=True)):
        pc = controllers.get(float(v))
        if pc is None:  # the law with this speed everywhere: v is already the speed flown here
            regions = tuple(replace(r, v_ref_m_s=None) for r in m.regions)
            mv = replace(m, v_ref_m_s=float(v), regions=regions, adaptive_speed=False)
            pc = PositionController(curve, mv, gains, scenario.vehicle, scenario.controller)
            controllers[float(v)] = pc
        tx, ty = curve.tangent(np.array([[x, y]]), pc.sigma)[0]
        z_ref = field.refs_s(float(x), float(y))[0]
        pc.update((float(x), float(y), -z_ref), (float(v * tx), float(v * ty), 0.0))
        dr, dp, dy, ddr, ddp, ddy = pc.reference_derivatives()
        tq[i] = (ixx * ddr + (izz - iyy) * dp * dy, iyy * ddp + (ixx - izz) * dr * dy, izz * ddy)
        thrust[i] = pc.output().thrust_n
    return tq, thrust


def effective_speeds(scenario: Scenario, samples: PathSamples, v_m_s: F64) -> F64:
    """The speed flown at each sample: v_ref, or with ``movement.adaptive_speed`` the law's
    ``min(v_ref, sqrt(a_lat_max / kappa))``, a_lat_max = lateral_accel_fraction g tan(tilt_max)."""
    m = scenario.movement
    v = np.asarray(v_m_s, dtype=float)
    if not m.adaptive_speed:
        return v
    a_lat = (
        m.lateral_accel_fraction * G_M_S2 * math.tan(math.radians(scenario.controller.tilt_max_deg))
    )
    with np.errstate(divide="ignore"):
        cap = np.sqrt(a_lat / samples.kappa_1_m)
    return np.minimum(v, cap)


def budgets(
    scenario: Scenario,
    curve: Curve,
    gains: Gains,
    samples: PathSamples,
    v_m_s: F64,
    rules: DesignRules,
    delay_comp_s: float,
) -> dict[str, Budget]:
    """Every budget at the speeds ``v_m_s`` (one per sample) along the path."""
    veh = scenario.vehicle
    kap = samples.kappa_1_m
    v_m_s = effective_speeds(scenario, samples, v_m_s)
    drag_1_s = scenario.disturbances.wind.drag_coeff_n_s_m / veh.mass_kg
    a_lat = np.hypot(v_m_s * v_m_s * kap, drag_1_s * v_m_s)
    tilt_lim = rules.tilt_margin * G_M_S2 * math.tan(math.radians(scenario.controller.tilt_max_deg))
    thrust = veh.mass_kg * np.hypot(G_M_S2, a_lat)
    thrust_lim = rules.thrust_margin * 4.0 * veh.motor_max_thrust_n
    tq, u = reference_torques(scenario, curve, gains, samples, v_m_s)
    noise = np.array(torque_noise_std_nm(scenario, gains))
    arm = veh.arm_length_m / math.sqrt(2.0)
    need = np.abs(tq) + rules.noise_sigmas * noise
    diff = (need[:, 0] + need[:, 1]) / (4.0 * arm) + need[:, 2] / (4.0 * veh.moment_coeff_m)
    headroom = np.minimum(u / 4.0, veh.motor_max_thrust_n - u / 4.0)
    lag = lag_cross_track_m(scenario, gains, v_m_s, kap, delay_comp_s)
    err = np.hypot(lag, noise_cross_track_m(scenario, gains))
    out = {}
    for name, value, limit, unit in (
        ("tilt", a_lat, np.full_like(a_lat, tilt_lim), "m/s^2"),
        ("thrust", thrust, np.full_like(thrust, thrust_lim), "N"),
        ("torque", diff, rules.torque_margin * headroom, "N per motor"),
        ("tracking", err, np.full_like(err, rules.tolerance_m), "m"),
    ):
        ratio = value / limit
        i = int(np.argmax(ratio))
        p = samples.points_m[i]
        out[name] = Budget(
            name,
            float(value[i]),
            float(limit[i]),
            unit,
            float(ratio[i]),
            (float(p[0]), float(p[1])),
        )
    return out


def speeds_per_sample(scenario: Scenario, samples: PathSamples) -> F64:
    """The configured v_ref at each sample (the region's, else the default)."""
    m = scenario.movement
    v = np.full(len(samples.region), m.v_ref_m_s)
    for i, r in enumerate(m.regions):
        if r.v_ref_m_s is not None:
            v[samples.region == i] = r.v_ref_m_s
    return v
