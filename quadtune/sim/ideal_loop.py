"""The loop of the ``ideal`` model: a point mass flying the position law's commanded
acceleration exactly, the law evaluated inside every RK4 stage (:class:`IdealInnerLoop`), the
setting in which the closed-form transients must hold to integrator accuracy. Python, since
the law runs at every stage; logged at the log rate like the other loops."""

from __future__ import annotations

import time
from collections.abc import Callable

from quadtune.core.controller import Controller, TrajectoryController
from quadtune.core.errors import ConfigError
from quadtune.core.mixer import Mixer
from quadtune.core.params import Scenario
from quadtune.core.trajectory import Curve
from quadtune.sim.loop_result import LoopResult, every_steps, log_columns
from quadtune.sim.plant import IdealInnerLoop, VehicleState


def fly_ideal(
    s: Scenario,
    start: VehicleState,
    curve: Curve,
    ctrl: Controller,
    mixer: Mixer,
    n_steps: int,
    ctrl_every: int,
    progress: Callable[[float], None] | None,
) -> LoopResult:
    """A point mass flying the commanded acceleration exactly, evaluated at every RK4 stage."""
    if not isinstance(ctrl, TrajectoryController):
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
    log_every = every_steps(sim.log_rate_hz, dt)
    rows: list[tuple] = []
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
    wall = time.perf_counter() - wall0
    return LoopResult(log_columns(rows), wall_s=wall, limits=ctrl.limits)


def _read(plant: IdealInnerLoop, x: list[float]) -> tuple:
    st = plant.state(x)
    return st.pos_ned_m, st.vel_ned_m_s, st.q_ned_frd, st.omega_frd_rad_s
