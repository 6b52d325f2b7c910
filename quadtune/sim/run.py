"""The closed loop: plant, sampled noisy sensors, controller at its own rate, mixer, log.

Time base: the plant advances in fixed steps ``dt_s``; the controller runs every
``1 / control_rate_hz`` with a zero-order hold on its outputs; position and attitude sensors
sample the true state at their own rates (plus white noise and an optional delay) and are held
between samples; the log records the **true** state every ``1 / log_rate_hz``. Noise is drawn up
front from one seeded generator, so a run is reproducible and sensors that are switched off
cost nothing.

A run stops early, with the log so far kept, on NaN, a flip past 90 deg of tilt, or leaving
the bounding box (``simulation.bound_m``).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from quadtune.core import frames
from quadtune.core.controller import TrajectoryController, build_controller
from quadtune.core.mixer import Mixer
from quadtune.core.params import G_M_S2, Scenario
from quadtune.core.trajectory import Curve, build_curve
from quadtune.sim.plant import IdealInnerLoop, RigidBody, ThesisModel, VehicleState

LOG_FIELDS = (
    "t_s",
    "pos",
    "vel",
    "q",
    "omega",
    "ref",
    "thrust_n",
    "torque_nm",
    "motors_n",
    "att_err",
)


@dataclass
class SimResult:
    """What a run produced; ``log`` arrays are sampled at the log rate (true state)."""

    scenario: Scenario
    curve: Curve
    log: dict[str, np.ndarray]
    limits: dict[str, dict[str, float | int | None]]
    motor_saturation: dict[str, float | int]
    diverged: str | None
    sim_wall_s: float
    control_steps: int
    mixer: Mixer
    initial: VehicleState
    notes: list[str] = field(default_factory=list)


def initial_state(s: Scenario) -> VehicleState:
    """The configured initial state, with motors at the hover thrust."""
    i = s.initial
    q = frames.quat_from_euler(frames.rad_from_deg(i.euler_deg))
    hover = s.vehicle.mass_kg * G_M_S2 / 4.0
    return VehicleState(
        i.pos_ned_m,
        i.vel_ned_m_s,
        tuple(float(v) for v in q),  # type: ignore[arg-type]
        i.omega_frd_rad_s,
        (hover,) * 4,
    )


class _Sensor:
    """Samples a true signal at a rate with pre-drawn noise and an optional delay."""

    def __init__(self, rate_hz: float, delay_s: float, noise: np.ndarray | None) -> None:
        self.period = 1.0 / rate_hz
        self.next_t = 0.0
        self.delay = delay_s
        self.noise = noise
        self.k = 0
        self.history: deque[tuple[float, tuple[float, ...]]] = deque()
        self.value: tuple[float, ...] | None = None

    def due(self, t: float) -> bool:
        return t + 1e-12 >= self.next_t

    def sample(self, t: float, true_value: tuple[float, ...]) -> tuple[float, ...]:
        if self.delay > 0.0:
            self.history.append((t, true_value))
            while len(self.history) > 1 and self.history[1][0] <= t - self.delay + 1e-12:
                self.history.popleft()
            true_value = self.history[0][1]
        if self.noise is not None:
            n = self.noise[self.k % len(self.noise)]
            true_value = tuple(a + float(b) for a, b in zip(true_value, n, strict=False))
        self.k += 1
        self.next_t += self.period
        self.value = true_value
        return true_value


def _noisy_quat(q: tuple[float, ...], n: tuple[float, ...]) -> tuple[float, float, float, float]:
    """q * dq(n) for a small rotation vector n (rad)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    a, b, c = n[0] * 0.5, n[1] * 0.5, n[2] * 0.5
    qw, qx, qy, qz = (
        w - x * a - y * b - z * c,
        w * a + x + y * c - z * b,
        w * b - x * c + y + z * a,
        w * c + x * b - y * a + z,
    )
    s = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    return qw / s, qx / s, qy / s, qz / s


class _Gusts:
    """First-order Gauss-Markov gusts around the mean wind, stepped at the control rate."""

    def __init__(self, scenario: Scenario, rng: np.random.Generator, n: int, dt_s: float) -> None:
        w = scenario.disturbances.wind
        self.mean = np.array(w.mean_ned_m_s, dtype=float)
        self.decay = math.exp(-dt_s / w.gust_tau_s)
        scale = w.gust_std_m_s * math.sqrt(1.0 - self.decay**2)
        self.kicks = rng.standard_normal((n + 1, 3)) * scale if w.gust_std_m_s > 0 else None
        self.gust = np.zeros(3)
        self.k = 0

    def step(self) -> np.ndarray | None:
        """The wind (NED, m/s) for the next control period, or None if it never changes."""
        if self.kicks is None:
            return None
        self.gust = self.gust * self.decay + self.kicks[min(self.k, len(self.kicks) - 1)]
        self.k += 1
        return self.mean + self.gust


def _noise(rng: np.random.Generator, n: int, stds: tuple[float, ...]) -> np.ndarray | None:
    if not any(stds):
        return None
    return rng.standard_normal((n, len(stds))) * np.array(stds)


def simulate(scenario: Scenario, progress: Callable[[float], None] | None = None) -> SimResult:
    """Fly the scenario; ``progress`` gets the simulated fraction now and then."""
    s = scenario
    sim = s.simulation
    start = initial_state(s)
    curve = build_curve(s.trajectory, (start.pos_ned_m[0], start.pos_ned_m[1]))
    dt = sim.dt_s
    n_steps = int(round(sim.duration_s / dt))
    ctrl_every = int(round(1.0 / (sim.control_rate_hz * dt)))
    log_every = int(round(1.0 / (sim.log_rate_hz * dt)))
    ctrl = build_controller(s, curve, ctrl_every * dt)
    mixer = Mixer(s.vehicle)
    rng = np.random.default_rng(sim.seed)
    ps, at = s.sensors.position, s.sensors.attitude
    n_pos = int(sim.duration_s * ps.rate_hz) + 2
    n_att = int(sim.duration_s * at.rate_hz) + 2
    pos_sensor = _Sensor(
        ps.rate_hz,
        ps.delay_s,
        _noise(rng, n_pos, (ps.pos_noise_std_m,) * 3 + (ps.vel_noise_std_m_s,) * 3),
    )
    ang = math.radians(at.angle_noise_std_deg)
    rate = math.radians(at.rate_noise_std_deg_s)
    att_sensor = _Sensor(at.rate_hz, at.delay_s, _noise(rng, n_att, (0.0,) * 4 + (rate,) * 3))
    att_angle_noise = _noise(rng, n_att, (ang,) * 3)
    gusts = _Gusts(s, rng, n_steps // ctrl_every + 1, ctrl_every * dt)

    model = sim.model
    if model == "ideal":
        if not isinstance(ctrl, TrajectoryController):
            from quadtune.core.errors import ConfigError

            raise ConfigError(
                "simulation.model: 'ideal' flies the structural law only; "
                "set controller.type: structural"
            )
        pc = ctrl.position

        def law(
            p: tuple[float, float, float], v: tuple[float, float, float]
        ) -> tuple[float, float, float]:
            pc.update(p, v)
            return pc.output().accel_cmd_ned_m_s2

        plant: RigidBody | ThesisModel | IdealInnerLoop = IdealInnerLoop(s, law)
    elif model == "thesis":
        plant = ThesisModel(s)
    else:
        plant = RigidBody(s)
    x = plant.initial(start)

    rows: list[tuple] = []
    cmds = list(start.motor_thrust_n)
    controls = (0.0, 0.0, 0.0, s.vehicle.mass_kg * G_M_S2)
    ref = (0.0, 0.0, 0.0)
    sat_steps = 0
    diverged = None
    bound = sim.bound_m
    wall0 = time.perf_counter()
    report_every = max(1, n_steps // 50)
    meas_pv = None
    meas_att = None
    for i in range(n_steps + 1):
        t = i * dt
        st = _read(plant, x)
        if i % log_every == 0:
            err = (
                ctrl.attitude.last_error_rad
                if isinstance(ctrl, TrajectoryController)
                else (0.0, 0.0, 0.0)
            )
            rows.append(
                (t, st[0], st[1], st[2], st[3], ref, controls[3], controls[:3], tuple(cmds), err)
            )
        if i == n_steps:
            break
        diverged = _diverged(st, bound)
        if diverged:
            diverged = f"at t={t:.3f} s: {diverged}"
            break
        if model == "ideal":
            x = plant.step(t, x, dt)  # type: ignore[call-arg]
            if i % ctrl_every == 0:
                pc.update(st[0], st[1])
                ref = pc.get_ref_angles()
                controls = (0.0, 0.0, 0.0, pc.get_thrust())
            continue
        if pos_sensor.due(t):
            meas_pv = pos_sensor.sample(t, (*st[0], *st[1]))
        if att_sensor.due(t):
            k = att_sensor.k
            a = att_sensor.sample(t, (*st[2], *st[3]))
            q_m = (
                a[:4]
                if att_angle_noise is None
                else _noisy_quat(a[:4], att_angle_noise[k % len(att_angle_noise)])
            )
            meas_att = (q_m, a[4:7])
        if i % ctrl_every == 0:
            wind = gusts.step()
            if wind is not None and isinstance(plant, RigidBody):
                plant.set_wind(wind)
            ctrl.linear_update(meas_pv[:3], meas_pv[3:6], t)  # type: ignore[index]
            ctrl.angular_update(*meas_att)  # type: ignore[misc]
            controls = ctrl.get_controls()
            ref = ctrl.reference()
            if model == "thesis":
                plant.set_input(controls[:3], controls[3])  # type: ignore[union-attr]
            else:
                m, sat = mixer.mix(*controls)
                cmds = list(m)
                sat_steps += sat
        x = plant.step(t, x, dt) if model == "thesis" else plant.step(t, x, cmds, dt)  # type: ignore[call-arg]
        if progress is not None and i % report_every == 0:
            progress(i / n_steps)
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress(1.0)
    log = _columns(rows)
    return SimResult(
        scenario=s,
        curve=curve,
        log=log,
        limits={k: v.as_dict() for k, v in ctrl.limits.items()},
        motor_saturation={"steps": sat_steps, "time_s": round(sat_steps * ctrl_every * dt, 9)},
        diverged=diverged,
        sim_wall_s=wall,
        control_steps=n_steps // ctrl_every,
        mixer=mixer,
        initial=start,
    )


def _read(plant: RigidBody | ThesisModel | IdealInnerLoop, x: list[float]) -> tuple:
    if isinstance(plant, RigidBody):
        return (
            (x[0], x[1], x[2]),
            (x[3], x[4], x[5]),
            (x[6], x[7], x[8], x[9]),
            (x[10], x[11], x[12]),
        )
    st = plant.state(x)
    return st.pos_ned_m, st.vel_ned_m_s, st.q_ned_frd, st.omega_frd_rad_s


def _diverged(st: tuple, bound: float) -> str | None:
    pos, _, q, _ = st
    x, y, z = pos
    b3z = 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2])
    # one comparison chain: NaN fails every comparison, so it lands in the slow path too
    if abs(x) <= bound and abs(y) <= bound and abs(z) <= bound and b3z >= 0.0:
        return None
    if not all(math.isfinite(v) for v in (*pos, *q)):
        return "the state became NaN"
    b3z = 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2])
    if b3z < 0.0:
        return "the vehicle flipped past 90 deg of tilt"
    if max(abs(pos[0]), abs(pos[1]), abs(pos[2])) > bound:
        return f"the vehicle left the bounding box |x|, |y|, |z| <= {bound:g} m"
    return None


def _columns(rows: list[tuple]) -> dict[str, np.ndarray]:
    if not rows:
        return {k: np.zeros((0,)) for k in LOG_FIELDS}
    cols = list(zip(*rows, strict=True))
    return {k: np.array(c, dtype=float) for k, c in zip(LOG_FIELDS, cols, strict=True)}
