"""A scenario through the compiled loop (:func:`quadtune.sim.compiled_loop.fly_kernel`): its
records filled from the scenario, the curve's tape compiled, the flight read back.

The curve's tape is generated as source from the validated expression tree
(:func:`quadtune.core.expr.tape_source`) and compiled once per formula structure; its constants
are an argument, so a sweep over a radius compiles it once.

Covered: the rigid-body and thesis models with the structural controller (every
``ref_derivatives`` option, the analytic one with its 4th-order tape, and the position-delay
prediction) and the SE(3) baseline (:mod:`quadtune.core.se3`), every sensor option (noise,
delay, rates), wind with gusts. The ideal inner loop, which evaluates the law inside every RK4
stage, flies :mod:`quadtune.sim.ideal_loop` (:func:`supported` says which).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from quadtune.core import expr, movement
from quadtune.core.attitude import AttitudeController
from quadtune.core.controller import Controller, Se3Controller, TrajectoryController
from quadtune.core.errors import ConfigError
from quadtune.core.limits import LimitCounter
from quadtune.core.mixer import Mixer
from quadtune.core.params import G_M_S2, Scenario
from quadtune.core.position import grad_error
from quadtune.core.trajectory import Curve, derivative_nodes
from quadtune.sim.compiled_loop import TAPE_SIG, fly_kernel
from quadtune.sim.compiled_records import (
    LIMIT_NAMES,
    LIMITS,
    LOG,
    LOG_FIELDS,
    PARAMS,
    STATE,
    STATUS_GRAD,
)
from quadtune.sim.loop_result import LoopResult, divergence_reason, every_steps
from quadtune.sim.noise import Noise, draw_noise
from quadtune.sim.plant import RigidBody, ThesisModel, VehicleState
from quadtune.sim.plant_kernels import RIGID_BODY, THESIS_BODY

__all__ = ["Flight", "compiled_tape", "fly", "fly_scenario", "supported"]


def supported(scenario: Scenario) -> bool:
    """Whether the compiled loop flies this scenario (else the ideal model's loop does)."""
    return scenario.simulation.model in ("rigid_body", "thesis")


Law = TrajectoryController | Se3Controller
_TAPES: dict[str, Any] = {}
_TAPE_LOCK = threading.Lock()


def compiled_tape(nodes: tuple[expr.Node, ...]) -> tuple[Any, np.ndarray]:
    """A curve's tape (e.g. f and its five derivatives) as a compiled function (writing the
    nodes' values into its ``out`` argument), and its constants.

    The source comes from the validated tree (never from the formula's text) and is compiled
    once per structure and process.
    """
    source, consts = expr.tape_source(nodes)
    with _TAPE_LOCK:
        fn = _TAPES.get(source)
        if fn is None:
            namespace: dict[str, Any] = {}
            exec(compile(source, "<quadtune tape>", "exec"), {"math": math}, namespace)
            fn = njit(TAPE_SIG, cache=False, error_model="numpy", nogil=True)(namespace["tape"])
            _TAPES[source] = fn
    return fn, np.array(consts, dtype=float)


@dataclass(frozen=True)
class Flight:
    """What the compiled loop returns."""

    log: dict[str, np.ndarray]
    limits: dict[str, LimitCounter]
    sat_steps: int
    status: int  # 0, a divergence code, or STATUS_GRAD
    stop_t_s: float
    stop_xy_m: tuple[float, float]
    wall_s: float


def _params(s: Scenario, ctrl: Law, mix: Mixer, n_steps: int, ctrl_every: int) -> np.ndarray:
    """The flight's PARAMS record (in a 1-element array)."""
    sim, sens = s.simulation, s.sensors
    params = np.zeros(1, PARAMS)
    p = params[0]
    p["dt_s"], p["n_steps"], p["ctrl_every"] = sim.dt_s, n_steps, ctrl_every
    p["log_every"] = every_steps(sim.log_rate_hz, sim.dt_s)
    p["bound_m"], p["ctrl_dt_s"] = sim.bound_m, ctrl.dt_s
    p["thesis"] = sim.model == "thesis"
    pc = ctrl.position
    ac = (
        ctrl.attitude
        if isinstance(ctrl, TrajectoryController)
        else AttitudeController(s.vehicle, s.gains, s.controller, s.trim)
    )
    if isinstance(ctrl, Se3Controller):
        p["se3"] = True
        p["se3_kx"], p["se3_kv"], p["se3_kr"], p["se3_kw"] = ctrl.kx, ctrl.kv, ctrl.kr, ctrl.kw
        _fill(p["se3_limits"], ctrl.vehicle_limits())
    _fill(p["law"], pc.law())
    _fill(p["limits"], pc.attitude_limits())
    _fill(p["yaw"], pc.yaw_mode())
    p["z_ref_m"], p["v_ref_m_s"] = s.movement.z_ref_m, s.movement.v_ref_m_s
    _fill(p["att_gains"], ac.gains())
    p["inertia_kg_m2"], p["trim_frd_nm"] = ac.inertia, ac.trim_frd_nm
    p["filtered"], p["tau_s"] = ac.filtered, ac.tau_s
    p["mixer_cols"] = mix.cols
    p["f_max_n"] = mix.f_max_n
    p["pv_period_s"], p["pv_delay_s"] = 1.0 / sens.position.rate_hz, sens.position.delay_s
    p["att_period_s"], p["att_delay_s"] = 1.0 / sens.attitude.rate_hz, sens.attitude.delay_s
    wind = s.disturbances.wind
    p["gust_decay"] = math.exp(-ctrl.dt_s / wind.gust_tau_s)
    p["wind_mean_ned_m_s"] = wind.mean_ned_m_s
    p["com_xy_frd_m"] = s.disturbances.com_offset_frd_m[:2]
    p["hover_n"] = s.vehicle.mass_kg * G_M_S2
    p["analytic"] = s.controller.ref_derivatives == "analytic"
    p["position_delay_s"] = s.controller.position_delay_s
    return params


def _fill(rec: np.void, values: NamedTuple) -> None:
    """A record's fields from the NamedTuple of the same field names (nested ones too)."""
    for name, value in zip(values._fields, values, strict=True):
        if isinstance(value, tuple):
            _fill(rec[name], value)  # type: ignore[arg-type]
        else:
            rec[name] = value


def _state(hover_n: float, cmd0: tuple[float, ...]) -> np.ndarray:
    """The loop's STATE record before the first step (in a 1-element array)."""
    state = np.zeros(1, STATE)
    st = state[0]
    st["att"][0] = 1.0  # the held attitude before the first sample: level
    st["ctrl"][3] = hover_n
    st["cmd"] = cmd0
    st["q_last"][0] = 1.0
    st["thrust_last"] = hover_n
    return state


def _arr(a: np.ndarray | None, width: int) -> np.ndarray:
    return np.zeros((0, width)) if a is None else np.ascontiguousarray(a, dtype=float)


def fly(
    s: Scenario,
    x0: np.ndarray,
    cmd0: tuple[float, ...],
    curve: Curve,
    ctrl: Law,
    mix: Mixer,
    n_steps: int,
    ctrl_every: int,
    noise: Noise,
) -> Flight:
    """Fly one scenario in the compiled loop from the plant state x0 and motor thrusts cmd0."""
    params = _params(s, ctrl, mix, n_steps, ctrl_every)
    thesis = s.simulation.model == "thesis"
    body = RigidBody(s).params.copy() if not thesis else np.zeros(1, RIGID_BODY)
    tp = ThesisModel(s).params if thesis else np.zeros(1, THESIS_BODY)
    tape, tc = compiled_tape(curve.nodes)
    tape4, tc4 = (tape, tc)
    if s.controller.ref_derivatives == "analytic":
        tape4, tc4 = compiled_tape(derivative_nodes(curve.nodes[0], 4))
    rows, verts = ctrl.position.field.rows, ctrl.position.field.verts
    hist = n_steps + 2
    pv_hist = np.zeros((hist if s.sensors.position.delay_s > 0 else 0, 7))
    att_hist = np.zeros((hist if s.sensors.attitude.delay_s > 0 else 0, 8))
    log = np.zeros(n_steps // int(params[0]["log_every"]) + 1, LOG)
    limits = np.zeros(1, LIMITS)
    for name in LIMIT_NAMES:
        limits[0][name]["first_t_s"] = limits[0][name]["last_t_s"] = math.nan
    state = _state(float(params[0]["hover_n"]), cmd0)
    wall0 = time.perf_counter()
    rows_a = np.array(rows, dtype=float).reshape(-1, movement.R_SIZE)
    verts_a = np.array(verts, dtype=float).reshape(-1, 2)
    x0_a = np.ascontiguousarray(x0, dtype=float)
    fly_kernel(params, body, tp, tape, tc, tape4, tc4, rows_a, verts_a, x0_a, _arr(noise.pos, 6),
         _arr(noise.att, 7), _arr(noise.angle, 3), _arr(noise.kicks, 3), pv_hist, att_hist, log,
         limits, state)  # fmt: skip
    wall = time.perf_counter() - wall0
    st, lim = state[0], limits[0]
    n = int(st["rows"])
    counters = {
        name: LimitCounter.from_values(name, *(float(lim[name][k]) for k in _COUNTS))
        for name in LIMIT_NAMES
    }
    return Flight(
        log={k: np.ascontiguousarray(log[k][:n]) for k in LOG_FIELDS},
        limits=counters,
        sat_steps=int(st["sat_steps"]),
        status=int(st["status"]),
        stop_t_s=float(st["stop_t_s"]),
        stop_xy_m=(float(st["stop_xy_m"][0]), float(st["stop_xy_m"][1])),
        wall_s=wall,
    )


#: The fields of a COUNTER record that LimitCounter.from_values takes.
_COUNTS = ("steps", "time_s", "episodes", "first_t_s", "last_t_s")


def fly_scenario(
    s: Scenario,
    start: VehicleState,
    curve: Curve,
    ctrl: Controller,
    mixer: Mixer,
    n_steps: int,
    ctrl_every: int,
    progress: Callable[[float], None] | None = None,
) -> LoopResult:
    """The scenario's flight in the compiled loop (a loop of
    :func:`quadtune.sim.simulate.fly_with`; no progress reports)."""
    if not isinstance(ctrl, TrajectoryController | Se3Controller) or not supported(s):
        raise ConfigError(
            "simulation.model: the compiled loop flies the rigid_body and thesis models; "
            f"{s.simulation.model!r} flies its own loop"
        )
    noise = draw_noise(s, n_steps, ctrl_every)
    if s.simulation.model == "thesis":
        x0, cmd0 = ThesisModel(s).initial(start), (0.0, 0.0, 0.0, 0.0)
    else:
        x0, cmd0 = RigidBody(s).initial(start), start.motor_thrust_n
    flight = fly(s, x0, cmd0, curve, ctrl, mixer, n_steps, ctrl_every, noise)
    run = LoopResult(flight.log, flight.wall_s, flight.sat_steps, limits=flight.limits)
    if flight.status == STATUS_GRAD:
        raise grad_error(*flight.stop_xy_m)
    if flight.status:
        reason = divergence_reason(flight.status, s.simulation.bound_m)
        run.diverged = f"at t={flight.stop_t_s:.3f} s: {reason}"
    return run
