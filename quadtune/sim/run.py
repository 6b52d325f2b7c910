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
from typing import Any

import numpy as np

from quadtune.core import frames
from quadtune.core.controller import (
    Controller,
    Se3Controller,
    TrajectoryController,
    build_controller,
)
from quadtune.core.limits import LimitCounter
from quadtune.core.mixer import Mixer
from quadtune.core.params import G_M_S2, Scenario
from quadtune.core.position import grad_error
from quadtune.core.trajectory import Curve, build_curve
from quadtune.sim.kernels import (
    DIVERGED_BOX,
    DIVERGED_FLIP,
    DIVERGED_NAN,
    divergence_code,
    noisy_quat_s,
)
from quadtune.sim.plant import (
    IdealInnerLoop,
    RigidBody,
    ThesisModel,
    VehicleState,
    rigid_parts,
)

#: The keys of :attr:`SimResult.log`, in the order of a loop's log rows: time; true position,
#: velocity (NED), attitude (FRD in NED, scalar first) and body rates (FRD); the reference
#: (roll, pitch, yaw); the commanded total thrust and torque (FRD); the motor thrust commands
#: (PX4 order); the attitude error E of the structural law (zeros for other controllers).
LOG_FIELDS = (
    "t_s",
    "pos_ned_m",
    "vel_ned_m_s",
    "q_ned_frd",
    "omega_frd_rad_s",
    "euler_ref_rad",
    "thrust_n",
    "torque_frd_nm",
    "motor_thrust_n",
    "att_err_rad",
)


@dataclass
class SimResult:
    """What a run produced; ``log`` arrays (keys :data:`LOG_FIELDS`) at the log rate, true state."""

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


def scenario_curve(s: Scenario) -> Curve:
    """The scenario's curve, traced from its initial position, with the compiled polyline
    search (the same feet as the numpy one)."""
    from quadtune.sim.engine import nearest_on_polyline

    start = s.initial.pos_ned_m
    return build_curve(s.trajectory, (start[0], start[1]), polyline_search=nearest_on_polyline)


class _Sensor:
    """Samples a true signal at a rate, with pre-drawn noise and an optional delay; holds it."""

    def __init__(self, rate_hz: float, delay_s: float, noise: np.ndarray | None) -> None:
        self.period = 1.0 / rate_hz
        self.next_t = 0.0
        self.delay = delay_s
        self.noise = noise
        self.k = 0
        self.history: deque[tuple[float, tuple[float, ...]]] = deque()
        self.value: tuple[float, ...] = ()

    def sample(self, t: float, true_value: tuple[float, ...]) -> tuple[float, ...]:
        """Take a sample at time t (s) of the true value; returns the measurement."""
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


class _Sensors:
    """Position/velocity and attitude/rate sensors of a scenario."""

    def __init__(self, s: Scenario, rng: np.random.Generator) -> None:
        ps, at = s.sensors.position, s.sensors.attitude
        n_steps = int(round(s.simulation.duration_s / s.simulation.dt_s))
        n_pos = _samples(s.simulation.duration_s, ps.rate_hz, n_steps)
        n_att = _samples(s.simulation.duration_s, at.rate_hz, n_steps)
        pos_std = (ps.pos_noise_std_m,) * 3 + (ps.vel_noise_std_m_s,) * 3
        self.pv = _Sensor(ps.rate_hz, ps.delay_s, _noise(rng, n_pos, pos_std))
        rate = math.radians(at.rate_noise_std_deg_s)
        self.att = _Sensor(at.rate_hz, at.delay_s, _noise(rng, n_att, (0.0,) * 4 + (rate,) * 3))
        self.angle_noise = _noise(rng, n_att, (math.radians(at.angle_noise_std_deg),) * 3)
        self.q: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
        self.omega: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def update(self, t: float, st: tuple) -> None:
        """Sample whichever sensor is due at time t (s) from the true state st."""
        if t + 1e-12 >= self.pv.next_t:
            self.pv.sample(t, (*st[0], *st[1]))
        att = self.att
        if t + 1e-12 >= att.next_t:
            k = att.k
            a = att.sample(t, (*st[2], *st[3]))
            noise = self.angle_noise
            q = a[:4] if noise is None else _noisy_quat(a[:4], noise[k % len(noise)])
            self.q = (q[0], q[1], q[2], q[3])
            self.omega = (a[4], a[5], a[6])

    def position(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        v = self.pv.value
        return (v[0], v[1], v[2]), (v[3], v[4], v[5])


def _noisy_quat(q: tuple[float, ...], n: np.ndarray) -> tuple[float, float, float, float]:
    """q * dq(n) for a small rotation vector n (rad), renormalised."""
    return noisy_quat_s(q[0], q[1], q[2], q[3], float(n[0]), float(n[1]), float(n[2]))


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


#: What one run may take unless overridden (``simulate --no-limits``): the estimated memory of
#: its arrays and log [bytes] and the estimated wall time [s].
MAX_RUN_MEMORY_BYTES = 2 << 30
MAX_RUN_WALL_S = 3600.0
#: Cost model of :func:`estimate_run`: bytes per logged row (Python rows, then arrays and the
#: ULog's copies), wall seconds per integration step (rigid body, measured on 2 cores).
_BYTES_PER_LOG_ROW = 2048
_WALL_S_PER_STEP = 60e-6


@dataclass(frozen=True)
class RunEstimate:
    """A run's size before it starts: steps, logged rows, memory [bytes] and wall time [s]."""

    steps: int
    log_rows: int
    memory_bytes: int
    wall_s: float

    def over_limits(self) -> str | None:
        """Why the run is beyond :data:`MAX_RUN_MEMORY_BYTES` / :data:`MAX_RUN_WALL_S`, or None."""
        if self.memory_bytes > MAX_RUN_MEMORY_BYTES:
            return (
                f"about {self.memory_bytes / 2**30:.3g} GiB of memory"
                f" (limit {MAX_RUN_MEMORY_BYTES / 2**30:g} GiB)"
            )
        if self.wall_s > MAX_RUN_WALL_S:
            return f"about {self.wall_s:.3g} s of computing (limit {MAX_RUN_WALL_S:g} s)"
        return None


def _samples(duration_s: float, rate_hz: float, n_steps: int) -> int:
    """Samples a sensor takes: one per period, at most one per integration step."""
    return int(min(duration_s * rate_hz, n_steps)) + 2


def estimate_run(s: Scenario) -> RunEstimate:
    """The size of the run ``s`` asks for, from its durations and rates (no allocation)."""
    sim = s.simulation
    steps = sim.duration_s / sim.dt_s
    if not steps < 2**62:
        steps = 2.0**62
    n_steps = int(round(steps))
    log_rows = n_steps // max(1, _every(sim.log_rate_hz, sim.dt_s)) + 1
    ctrl = n_steps // max(1, _every(sim.control_rate_hz, sim.dt_s)) + 1
    ps, at = s.sensors.position, s.sensors.attitude
    n_pos = _samples(sim.duration_s, ps.rate_hz, n_steps)
    n_att = _samples(sim.duration_s, at.rate_hz, n_steps)
    pos_noise = ps.pos_noise_std_m > 0 or ps.vel_noise_std_m_s > 0
    floats = 6 * n_pos * pos_noise + 7 * n_att * (at.rate_noise_std_deg_s > 0)
    floats += 3 * n_att * (at.angle_noise_std_deg > 0) + 3 * ctrl * (
        s.disturbances.wind.gust_std_m_s > 0
    )
    noise = floats * 8 * 2  # float64, drawn only when switched on, with a temporary each
    metrics = int(min(sim.duration_s, 2.0**52) * 1000) * 8 * 8  # the 1 kHz closed-form curves
    memory = log_rows * _BYTES_PER_LOG_ROW + noise + metrics
    return RunEstimate(n_steps, log_rows, memory, n_steps * _WALL_S_PER_STEP)


def simulate(
    scenario: Scenario,
    progress: Callable[[float], None] | None = None,
    *,
    compiled: bool | None = None,
    curve: Curve | None = None,
) -> SimResult:
    """Fly the scenario; ``progress`` gets the simulated fraction now and then.

    ``compiled``: fly the compiled loop (:mod:`quadtune.sim.engine`; the default wherever it
    covers the scenario) or the Python loop (False), which gives the same flight. ``curve``:
    the scenario's curve if already built (:func:`scenario_curve`).
    """
    s = scenario
    sim = s.simulation
    start = initial_state(s)
    curve = scenario_curve(s) if curve is None else curve
    dt = sim.dt_s
    n_steps = int(round(sim.duration_s / dt))
    ctrl_every = int(round(1.0 / (sim.control_rate_hz * dt)))
    ctrl = build_controller(s, curve, ctrl_every * dt)
    mixer = Mixer(s.vehicle)
    if compiled is None:
        from quadtune.sim import engine

        compiled = engine.supported(s)
    if compiled:
        log, run = _compiled_loop(s, start, curve, ctrl, mixer, n_steps, ctrl_every)
    else:
        loop = _ideal_loop if sim.model == "ideal" else _flight_loop
        rows, run = loop(s, start, ctrl, mixer, n_steps, ctrl_every, progress)
        log = _columns(rows)
    if progress is not None:
        progress(1.0)
    return SimResult(
        scenario=s,
        curve=curve,
        log=log,
        limits={k: v.as_dict() for k, v in run.limits.items()},
        motor_saturation={
            "steps": run.sat_steps,
            "time_s": round(run.sat_steps * ctrl_every * dt, 9),
        },
        diverged=run.diverged,
        sim_wall_s=run.wall_s,
        control_steps=n_steps // ctrl_every,
        mixer=mixer,
        initial=start,
    )


@dataclass
class _Run:
    """What a loop reports besides its log rows."""

    wall_s: float = 0.0
    sat_steps: int = 0
    diverged: str | None = None
    limits: dict[str, LimitCounter] = field(default_factory=dict)


def _every(rate_hz: float, dt: float) -> int:
    return int(round(1.0 / (rate_hz * dt)))


def _error(ctrl: Controller) -> tuple[float, float, float]:
    if isinstance(ctrl, TrajectoryController):
        return ctrl.attitude.last_error_rad
    return (0.0, 0.0, 0.0)


class _RigidPlant:
    """The rigid body behind the mixer: motor commands held between control steps."""

    def __init__(self, s: Scenario, mixer: Mixer, start: VehicleState) -> None:
        self.body = RigidBody(s)
        self.mixer = mixer
        self.cmds: tuple[float, float, float, float] = start.motor_thrust_n
        self.x0 = self.body.initial(start)

    def read(self, x: np.ndarray) -> tuple:
        return rigid_parts(x.tolist())

    def actuate(self, controls: tuple[float, float, float, float]) -> bool:
        self.cmds, saturated = self.mixer.mix(*controls)
        return saturated

    def advance(self, t: float, x: np.ndarray, h: float) -> np.ndarray:
        return self.body.step(t, x, self.cmds, h)

    def set_wind(self, wind_ned_m_s: np.ndarray) -> None:
        self.body.set_wind(wind_ned_m_s)


class _ThesisPlant:
    """The thesis's model: torques and thrust applied directly (no mixer, motors or wind)."""

    cmds = (0.0, 0.0, 0.0, 0.0)

    def __init__(self, s: Scenario, start: VehicleState) -> None:
        self.model = ThesisModel(s)
        self.x0 = self.model.initial(start)
        self.model.set_input((0.0, 0.0, 0.0), s.vehicle.mass_kg * G_M_S2)

    def read(self, x: np.ndarray) -> tuple:
        st = self.model.state(x)
        return st.pos_ned_m, st.vel_ned_m_s, st.q_ned_frd, st.omega_frd_rad_s

    def actuate(self, controls: tuple[float, float, float, float]) -> bool:
        self.model.set_input(controls[:3], controls[3])
        return False

    def advance(self, t: float, x: np.ndarray, h: float) -> np.ndarray:
        return self.model.step(t, x, h)

    def set_wind(self, wind_ned_m_s: np.ndarray) -> None:
        pass


def _flight_loop(
    s: Scenario,
    start: VehicleState,
    ctrl: Controller,
    mixer: Mixer,
    n_steps: int,
    ctrl_every: int,
    progress: Callable[[float], None] | None,
) -> tuple[list, _Run]:
    """Sensors, the controller at its rate, the plant's actuation and integration, the log."""
    sim = s.simulation
    dt = sim.dt_s
    rng = np.random.default_rng(sim.seed)
    sensors = _Sensors(s, rng)
    gusts = _Gusts(s, rng, n_steps // ctrl_every + 1, ctrl_every * dt)
    plant: _RigidPlant | _ThesisPlant
    plant = _ThesisPlant(s, start) if sim.model == "thesis" else _RigidPlant(s, mixer, start)
    read, actuate, advance = plant.read, plant.actuate, plant.advance
    x: Any = plant.x0  # the plant's own state vector: an array (rigid) or a list (thesis)
    log_every = _every(sim.log_rate_hz, dt)
    report_every = max(1, n_steps // 50)
    bound = sim.bound_m
    rows: list[tuple] = []
    controls = (0.0, 0.0, 0.0, s.vehicle.mass_kg * G_M_S2)
    ref = (0.0, 0.0, 0.0)
    run = _Run()
    wall0 = time.perf_counter()
    for i in range(n_steps + 1):
        t = i * dt
        st = read(x)
        reason = _diverged(st, bound)
        if reason:
            run.diverged = f"at t={t:.3f} s: {reason}"
            if not rows:  # diverged at the start: the log holds that state
                rows.append((t, *st, ref, controls[3], controls[:3], plant.cmds, _error(ctrl)))
            break
        if i < n_steps:
            sensors.update(t, st)
            if i % ctrl_every == 0:
                wind = gusts.step()
                if wind is not None:
                    plant.set_wind(wind)
                pos, vel = sensors.position()
                ctrl.linear_update(pos, vel, t)
                ctrl.angular_update(sensors.q, sensors.omega)
                controls = ctrl.get_controls()
                ref = ctrl.reference()
                run.sat_steps += actuate(controls)
        if i % log_every == 0:
            rows.append((t, *st, ref, controls[3], controls[:3], plant.cmds, _error(ctrl)))
        if i == n_steps:
            break
        x = advance(t, x, dt)
        if progress is not None and i % report_every == 0:
            progress(i / n_steps)
    run.wall_s = time.perf_counter() - wall0
    run.limits = ctrl.limits
    return rows, run


def _compiled_loop(
    s: Scenario,
    start: VehicleState,
    curve: Curve,
    ctrl: Controller,
    mixer: Mixer,
    n_steps: int,
    ctrl_every: int,
) -> tuple[dict[str, np.ndarray], _Run]:
    """The same flight as :func:`_flight_loop`, in the compiled loop (same noise draws)."""
    from quadtune.core.errors import ConfigError
    from quadtune.sim import engine

    if not isinstance(ctrl, TrajectoryController | Se3Controller) or not engine.supported(s):
        raise ConfigError(
            "simulation.model: the compiled loop flies the rigid_body and thesis models; "
            f"{s.simulation.model!r} flies the Python loop"
        )
    dt = s.simulation.dt_s
    rng = np.random.default_rng(s.simulation.seed)
    sensors = _Sensors(s, rng)
    gusts = _Gusts(s, rng, n_steps // ctrl_every + 1, ctrl_every * dt)
    noise = engine.Noise(sensors.pv.noise, sensors.att.noise, sensors.angle_noise, gusts.kicks)
    if s.simulation.model == "thesis":
        x0, cmd0 = _ThesisPlant(s, start).x0, (0.0, 0.0, 0.0, 0.0)
    else:
        x0, cmd0 = RigidBody(s).initial(start), start.motor_thrust_n
    flight = engine.fly(s, x0, cmd0, curve, ctrl, mixer, n_steps, ctrl_every, noise)
    run = _Run(wall_s=flight.wall_s, sat_steps=flight.sat_steps, limits=flight.limits)
    if flight.status == engine.STATUS_GRAD:
        raise grad_error(*flight.stop_xy_m)
    if flight.status:
        reason = divergence_reason(flight.status, s.simulation.bound_m)
        run.diverged = f"at t={flight.stop_t_s:.3f} s: {reason}"
    return flight.log, run


def _ideal_loop(
    s: Scenario,
    start: VehicleState,
    ctrl: Controller,
    mixer: Mixer,
    n_steps: int,
    ctrl_every: int,
    progress: Callable[[float], None] | None,
) -> tuple[list, _Run]:
    """A point mass flying the commanded acceleration exactly, evaluated at every RK4 stage."""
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

    sim = s.simulation
    dt = sim.dt_s
    plant = IdealInnerLoop(s, law)
    x = plant.initial(start)
    log_every = _every(sim.log_rate_hz, dt)
    rows: list[tuple] = []
    run = _Run()
    wall0 = time.perf_counter()
    for i in range(n_steps + 1):
        t = i * dt
        st = _read(plant, x)
        if i % log_every == 0:
            pc.update(st[0], st[1])
            controls = (0.0, 0.0, 0.0, pc.get_thrust())
            rows.append(
                (t, *st, pc.get_ref_angles(), controls[3], controls[:3], (0.0,) * 4, (0.0,) * 3)
            )
        if i == n_steps:
            break
        x = plant.step(t, x, dt)
    run.wall_s = time.perf_counter() - wall0
    run.limits = ctrl.limits
    return rows, run


def _read(plant: IdealInnerLoop, x: list[float]) -> tuple:
    st = plant.state(x)
    return st.pos_ned_m, st.vel_ned_m_s, st.q_ned_frd, st.omega_frd_rad_s


def divergence_reason(code: int, bound: float) -> str | None:
    """The message of a :func:`~quadtune.sim.kernels.divergence_code`."""
    if code == DIVERGED_NAN:
        return "the state became NaN"
    if code == DIVERGED_FLIP:
        return "the vehicle flipped past 90 deg of tilt"
    if code == DIVERGED_BOX:
        return f"the vehicle left the bounding box |x|, |y|, |z| <= {bound:g} m"
    return None


def _diverged(st: tuple, bound: float) -> str | None:
    (x, y, z), _, q, _ = st
    code = divergence_code(x, y, z, q[0], q[1], q[2], q[3], bound)
    return divergence_reason(code, bound) if code else None


_WIDTHS = {
    "pos_ned_m": (3,),
    "vel_ned_m_s": (3,),
    "q_ned_frd": (4,),
    "omega_frd_rad_s": (3,),
    "euler_ref_rad": (3,),
    "torque_frd_nm": (3,),
    "motor_thrust_n": (4,),
    "att_err_rad": (3,),
}


def _columns(rows: list[tuple]) -> dict[str, np.ndarray]:
    if not rows:  # stopped before the first sample: empty columns of the usual widths
        return {k: np.zeros((0, *_WIDTHS.get(k, ()))) for k in LOG_FIELDS}
    cols = list(zip(*rows, strict=True))
    return {k: np.array(c, dtype=float) for k, c in zip(LOG_FIELDS, cols, strict=True)}
