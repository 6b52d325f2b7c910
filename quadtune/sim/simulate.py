"""Fly a scenario: the closed loop of plant, sampled noisy sensors, controller at its own rate,
mixer and log, in the compiled loop (:mod:`quadtune.sim.compiled_run`), or, for the ``ideal``
model, in :mod:`quadtune.sim.ideal_loop`.

Time base: the plant advances in fixed steps ``dt_s``; the controller runs every
``1 / control_rate_hz`` with a zero-order hold on its outputs; position and attitude sensors
sample the true state at their own rates (plus white noise and an optional delay) and are held
between samples; the log records the **true** state every ``1 / log_rate_hz``. Noise is drawn up
front from one seeded generator (:mod:`quadtune.sim.noise`), so a run is reproducible and
sensors that are switched off cost nothing. The Python loop of :mod:`quadtune.sim.reference_loop`
flies the same flight interpreted, as the compiled loop's reference.

A run stops early, with the log so far kept, on NaN, a flip past 90 deg of tilt, or leaving
the bounding box (``simulation.bound_m``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from quadtune.core import frames
from quadtune.core.controller import Controller, build_controller
from quadtune.core.mixer import Mixer
from quadtune.core.params import G_M_S2, Scenario
from quadtune.core.trajectory import Curve, build_curve
from quadtune.sim.loop_result import LoopResult, every_steps
from quadtune.sim.noise import sensor_samples
from quadtune.sim.plant import VehicleState


@dataclass
class SimResult:
    """What a run produced; ``log`` arrays (keys :data:`quadtune.sim.loop_result.LOG_FIELDS`)
    at the log rate, true state."""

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
    from quadtune.sim.polyline import nearest_on_polyline

    start = s.initial.pos_ned_m
    return build_curve(s.trajectory, (start[0], start[1]), polyline_search=nearest_on_polyline)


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


def estimate_run(s: Scenario) -> RunEstimate:
    """The size of the run ``s`` asks for, from its durations and rates (no allocation)."""
    sim = s.simulation
    steps = sim.duration_s / sim.dt_s
    if not steps < 2**62:
        steps = 2.0**62
    n_steps = int(round(steps))
    log_rows = n_steps // max(1, every_steps(sim.log_rate_hz, sim.dt_s)) + 1
    ctrl = n_steps // max(1, every_steps(sim.control_rate_hz, sim.dt_s)) + 1
    ps, at = s.sensors.position, s.sensors.attitude
    n_pos = sensor_samples(sim.duration_s, ps.rate_hz, n_steps)
    n_att = sensor_samples(sim.duration_s, at.rate_hz, n_steps)
    pos_noise = ps.pos_noise_std_m > 0 or ps.vel_noise_std_m_s > 0
    floats = 6 * n_pos * pos_noise + 7 * n_att * (at.rate_noise_std_deg_s > 0)
    floats += 3 * n_att * (at.angle_noise_std_deg > 0) + 3 * ctrl * (
        s.disturbances.wind.gust_std_m_s > 0
    )
    noise = floats * 8 * 2  # float64, drawn only when switched on, with a temporary each
    metrics = int(min(sim.duration_s, 2.0**52) * 1000) * 8 * 8  # the 1 kHz closed-form curves
    memory = log_rows * _BYTES_PER_LOG_ROW + noise + metrics
    return RunEstimate(n_steps, log_rows, memory, n_steps * _WALL_S_PER_STEP)


Loop = Callable[
    [Scenario, VehicleState, Curve, Controller, Mixer, int, int, Callable[[float], None] | None],
    LoopResult,
]
"""A loop: (scenario, initial state, curve, controller, mixer, integration steps, steps per
control period, progress) -> its log and counts."""


def simulate(
    scenario: Scenario,
    progress: Callable[[float], None] | None = None,
    *,
    curve: Curve | None = None,
) -> SimResult:
    """Fly the scenario; ``progress`` gets the simulated fraction now and then.

    The rigid-body and thesis models fly the compiled loop, the ``ideal`` model its own
    (:mod:`quadtune.sim.ideal_loop`). ``curve``: the scenario's curve if already built
    (:func:`scenario_curve`).
    """
    if scenario.simulation.model == "ideal":
        from quadtune.sim.ideal_loop import fly_ideal

        return fly_with(scenario, fly_ideal, progress, curve)
    from quadtune.sim.compiled_run import fly_scenario

    return fly_with(scenario, fly_scenario, progress, curve)


def fly_with(
    scenario: Scenario,
    loop: Loop,
    progress: Callable[[float], None] | None = None,
    curve: Curve | None = None,
) -> SimResult:
    """Fly the scenario in the given loop: its controller, mixer and time base built here."""
    s = scenario
    sim = s.simulation
    start = initial_state(s)
    curve = scenario_curve(s) if curve is None else curve
    dt = sim.dt_s
    n_steps = int(round(sim.duration_s / dt))
    ctrl_every = every_steps(sim.control_rate_hz, dt)
    ctrl = build_controller(s, curve, ctrl_every * dt)
    mixer = Mixer(s.vehicle)
    run = loop(s, start, curve, ctrl, mixer, n_steps, ctrl_every, progress)
    if progress is not None:
        progress(1.0)
    return SimResult(
        scenario=s,
        curve=curve,
        log=run.log,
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
