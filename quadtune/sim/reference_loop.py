"""The Python reference loop: the flight of the compiled loop (:mod:`quadtune.sim.compiled_loop`),
step by step in interpreted Python with core's controller objects, for the rigid-body and thesis
models. It is the compiled loop's test oracle (the two give the same flight up to numba's last
bit) and the interpreted baseline of the benchmarks; :func:`quadtune.sim.simulate.simulate`
never flies it.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from quadtune.core.controller import Controller, TrajectoryController
from quadtune.core.errors import ConfigError
from quadtune.core.mixer import Mixer
from quadtune.core.params import G_M_S2, Scenario
from quadtune.core.trajectory import Curve
from quadtune.sim.loop_result import LoopResult, divergence_reason, every_steps, log_columns
from quadtune.sim.noise import Noise, draw_noise
from quadtune.sim.plant import RigidBody, ThesisModel, VehicleState, rigid_parts
from quadtune.sim.plant_kernels import divergence_code, noisy_quat_s
from quadtune.sim.simulate import SimResult, fly_with


def simulate_reference(
    scenario: Scenario,
    progress: Callable[[float], None] | None = None,
    *,
    curve: Curve | None = None,
) -> SimResult:
    """Fly the scenario in the Python reference loop (rigid-body and thesis models)."""
    if scenario.simulation.model not in ("rigid_body", "thesis"):
        raise ConfigError(
            "simulation.model: the reference loop flies the rigid_body and thesis models; "
            f"{scenario.simulation.model!r} flies its own loop"
        )
    return fly_with(scenario, fly_reference, progress, curve)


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

    def __init__(self, s: Scenario, noise: Noise) -> None:
        ps, at = s.sensors.position, s.sensors.attitude
        self.pv = _Sensor(ps.rate_hz, ps.delay_s, noise.pos)
        self.att = _Sensor(at.rate_hz, at.delay_s, noise.att)
        self.angle_noise = noise.angle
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

    def __init__(self, scenario: Scenario, noise: Noise) -> None:
        self.mean = np.array(scenario.disturbances.wind.mean_ned_m_s, dtype=float)
        self.decay = noise.gust_decay
        self.kicks = noise.kicks
        self.gust = np.zeros(3)
        self.k = 0

    def step(self) -> np.ndarray | None:
        """The wind (NED, m/s) for the next control period, or None if it never changes."""
        if self.kicks is None:
            return None
        self.gust = self.gust * self.decay + self.kicks[min(self.k, len(self.kicks) - 1)]
        self.k += 1
        return self.mean + self.gust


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


def fly_reference(
    s: Scenario,
    start: VehicleState,
    curve: Curve,
    ctrl: Controller,
    mixer: Mixer,
    n_steps: int,
    ctrl_every: int,
    progress: Callable[[float], None] | None,
) -> LoopResult:
    """Sensors, the controller at its rate, the plant's actuation and integration, the log."""
    sim = s.simulation
    dt = sim.dt_s
    noise = draw_noise(s, n_steps, ctrl_every)
    sensors = _Sensors(s, noise)
    gusts = _Gusts(s, noise)
    plant: _RigidPlant | _ThesisPlant
    plant = _ThesisPlant(s, start) if sim.model == "thesis" else _RigidPlant(s, mixer, start)
    read, actuate, advance = plant.read, plant.actuate, plant.advance
    x: Any = plant.x0  # the plant's own state vector: an array (rigid) or a list (thesis)
    log_every = every_steps(sim.log_rate_hz, dt)
    report_every = max(1, n_steps // 50)
    bound = sim.bound_m
    rows: list[tuple] = []
    controls = (0.0, 0.0, 0.0, s.vehicle.mass_kg * G_M_S2)
    ref = (0.0, 0.0, 0.0)
    sat_steps, diverged = 0, None
    wall0 = time.perf_counter()
    for i in range(n_steps + 1):
        t = i * dt
        st = read(x)
        reason = _diverged(st, bound)
        if reason:
            diverged = f"at t={t:.3f} s: {reason}"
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
                sat_steps += actuate(controls)
        if i % log_every == 0:
            rows.append((t, *st, ref, controls[3], controls[:3], plant.cmds, _error(ctrl)))
        if i == n_steps:
            break
        x = advance(t, x, dt)
        if progress is not None and i % report_every == 0:
            progress(i / n_steps)
    wall = time.perf_counter() - wall0
    return LoopResult(log_columns(rows), wall, sat_steps, diverged, ctrl.limits)


def _diverged(st: tuple, bound: float) -> str | None:
    (x, y, z), _, q, _ = st
    code = divergence_code(x, y, z, q[0], q[1], q[2], q[3], bound)
    return divergence_reason(code, bound) if code else None
