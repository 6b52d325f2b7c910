"""The compiled loop's Python side: fill the arrays of :func:`quadtune.sim.loop.fly_kernel`
from a scenario, compile the curve's tape, and read the flight back.

The curve's tape is generated as source from the validated expression tree
(:func:`quadtune.core.expr.tape_source`) and compiled once per formula structure; its constants
are an argument, so a sweep over a radius compiles it once.

Covered: the rigid-body and thesis models with the structural controller (every
``ref_derivatives`` option, the analytic one with its 4th-order tape, and the position-delay
prediction) and the SE(3) baseline (:mod:`quadtune.core.se3`), every sensor option (noise,
delay, rates), wind with gusts. The ideal inner loop, which evaluates the law inside every RK4
stage, flies the Python loop (:func:`supported` says which).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from quadtune.core import expr, movement
from quadtune.core.attitude import AttitudeController
from quadtune.core.controller import Se3Controller, TrajectoryController
from quadtune.core.limits import LimitCounter
from quadtune.core.mixer import Mixer
from quadtune.core.params import G_M_S2, Scenario
from quadtune.core.trajectory import Curve, derivative_nodes
from quadtune.sim.kernels import nearest_on_polyline
from quadtune.sim.layout import (
    F_ATT,
    F_CMD,
    F_CTRL,
    F_QLAST,
    F_SIZE,
    F_STOP_T,
    F_STOP_X,
    F_STOP_Y,
    F_THRUST_LAST,
    I_ANALYTIC,
    I_ATT_DELAY,
    I_ATT_GAINS,
    I_ATT_LIM,
    I_ATT_PERIOD,
    I_BOUND,
    I_CMD0,
    I_COLS,
    I_COM,
    I_CTRL_DT,
    I_CTRL_EVERY,
    I_DELAY,
    I_DT,
    I_FILTERED,
    I_FMAX,
    I_GUST_DECAY,
    I_HOVER_N,
    I_INERTIA,
    I_KR,
    I_KV,
    I_KW,
    I_KX,
    I_LAW,
    I_LOG_EVERY,
    I_NSTEPS,
    I_PV_DELAY,
    I_PV_PERIOD,
    I_SE3,
    I_SE3_LIM,
    I_TAU,
    I_THESIS,
    I_TRIM,
    I_V_REF,
    I_WIND_MEAN,
    I_YAW_FIXED,
    I_YAW_TANGENT,
    I_Z_REF,
    LIMIT_NAMES,
    LOG_SLICES,
    LOG_WIDTH,
    P_SIZE,
    S_ROWS,
    S_SAT,
    S_SIZE,
    S_STATUS,
    STATUS_GRAD,
)
from quadtune.sim.loop import TAPE_SIG, fly_kernel
from quadtune.sim.plant import RigidBody, ThesisModel

__all__ = [
    "STATUS_GRAD",
    "Flight",
    "Noise",
    "compiled_tape",
    "fly",
    "nearest_on_polyline",
    "supported",
]


def supported(scenario: Scenario) -> bool:
    """Whether the compiled loop flies this scenario (else the Python loop does)."""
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
class Noise:
    """The pre-drawn noise of a run (None where a source is off), drawn as the Python loop does."""

    pos: np.ndarray | None  # (n, 6): position (m) and velocity (m/s)
    att: np.ndarray | None  # (n, 7): 4 zero columns, body rates (rad/s)
    angle: np.ndarray | None  # (n, 3): small rotation (rad)
    kicks: np.ndarray | None  # (n, 3): gust increments (m/s)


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
    sim, sens = s.simulation, s.sensors
    p = np.zeros(P_SIZE)
    p[I_DT], p[I_NSTEPS], p[I_CTRL_EVERY] = sim.dt_s, n_steps, ctrl_every
    p[I_LOG_EVERY] = int(round(1.0 / (sim.log_rate_hz * sim.dt_s)))
    p[I_BOUND], p[I_CTRL_DT] = sim.bound_m, ctrl.dt_s
    p[I_THESIS] = 1.0 if sim.model == "thesis" else 0.0
    pc = ctrl.position
    ac = (
        ctrl.attitude
        if isinstance(ctrl, TrajectoryController)
        else AttitudeController(s.vehicle, s.gains, s.controller, s.trim)
    )
    if isinstance(ctrl, Se3Controller):
        p[I_SE3] = 1.0
        p[I_KX : I_KX + 3], p[I_KV : I_KV + 3] = ctrl.kx, ctrl.kv
        p[I_KR : I_KR + 3], p[I_KW : I_KW + 3] = ctrl.kr, ctrl.kw
        p[I_SE3_LIM : I_SE3_LIM + 4] = ctrl.limits_tuple()
    p[I_LAW : I_LAW + 8] = pc.law()
    p[I_ATT_LIM : I_ATT_LIM + 4] = pc.attitude_limits()
    p[I_YAW_TANGENT] = 0.0 if s.movement.yaw_mode == "fixed" else 1.0
    p[I_YAW_FIXED] = pc._yaw_fixed
    p[I_Z_REF], p[I_V_REF] = s.movement.z_ref_m, s.movement.v_ref_m_s
    p[I_ATT_GAINS : I_ATT_GAINS + 6] = ac.gains()
    p[I_INERTIA : I_INERTIA + 3] = ac.inertia
    p[I_TRIM : I_TRIM + 3] = ac.trim_frd_nm
    p[I_FILTERED], p[I_TAU] = (1.0 if ac.filtered else 0.0), ac.tau_s
    p[I_COLS : I_COLS + 16] = [v for row in mix.cols for v in row]
    p[I_FMAX] = mix.f_max_n
    p[I_PV_PERIOD], p[I_PV_DELAY] = 1.0 / sens.position.rate_hz, sens.position.delay_s
    p[I_ATT_PERIOD], p[I_ATT_DELAY] = 1.0 / sens.attitude.rate_hz, sens.attitude.delay_s
    wind = s.disturbances.wind
    p[I_GUST_DECAY] = math.exp(-ctrl.dt_s / wind.gust_tau_s)
    p[I_WIND_MEAN : I_WIND_MEAN + 3] = wind.mean_ned_m_s
    p[I_COM : I_COM + 2] = s.disturbances.com_offset_frd_m[:2]
    p[I_HOVER_N] = s.vehicle.mass_kg * G_M_S2
    p[I_ANALYTIC] = 1.0 if s.controller.ref_derivatives == "analytic" else 0.0
    p[I_DELAY] = s.controller.position_delay_s
    return p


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
    p = _params(s, ctrl, mix, n_steps, ctrl_every)
    p[I_CMD0 : I_CMD0 + 4] = cmd0
    body = RigidBody(s).params.copy() if s.simulation.model != "thesis" else np.zeros(1)
    tp = ThesisModel(s).params if s.simulation.model == "thesis" else np.zeros(1)
    tape, tc = compiled_tape(curve.nodes)
    tape4, tc4 = (tape, tc)
    if s.controller.ref_derivatives == "analytic":
        tape4, tc4 = compiled_tape(derivative_nodes(curve.nodes[0], 4))
    rows, verts = ctrl.position.field.rows, ctrl.position.field.verts
    hist = n_steps + 2
    pv_hist = np.zeros((hist if s.sensors.position.delay_s > 0 else 0, 7))
    att_hist = np.zeros((hist if s.sensors.attitude.delay_s > 0 else 0, 8))
    log = np.zeros((n_steps // int(p[I_LOG_EVERY]) + 1, LOG_WIDTH))
    lim = np.zeros((3, 6))
    lim[:, 3] = lim[:, 4] = math.nan
    ist = np.zeros(S_SIZE, dtype=np.int64)
    fst = np.zeros(F_SIZE)
    fst[F_ATT] = 1.0  # the held attitude before the first sample: level
    fst[F_CTRL + 3] = p[I_HOVER_N]
    fst[F_CMD : F_CMD + 4] = cmd0
    fst[F_QLAST] = 1.0
    fst[F_THRUST_LAST] = p[I_HOVER_N]
    wall0 = time.perf_counter()
    rows_a = np.array(rows, dtype=float).reshape(-1, movement.R_SIZE)
    verts_a = np.array(verts, dtype=float).reshape(-1, 2)
    x0_a = np.ascontiguousarray(x0, dtype=float)
    fly_kernel(p, body, tp, tape, tc, tape4, tc4, rows_a, verts_a, x0_a, _arr(noise.pos, 6),
         _arr(noise.att, 7), _arr(noise.angle, 3), _arr(noise.kicks, 3), pv_hist, att_hist, log,
         lim, ist, fst)  # fmt: skip
    wall = time.perf_counter() - wall0
    n = int(ist[S_ROWS])
    cols = {k: log[:n, a:b] for k, (a, b) in LOG_SLICES.items()}
    cols["t_s"], cols["thrust_n"] = cols["t_s"][:, 0].copy(), cols["thrust_n"][:, 0].copy()
    counters = {
        name: LimitCounter.from_values(name, *lim[k, :5]) for k, name in enumerate(LIMIT_NAMES)
    }
    return Flight(
        log={k: np.ascontiguousarray(v) for k, v in cols.items()},
        limits=counters,
        sat_steps=int(ist[S_SAT]),
        status=int(ist[S_STATUS]),
        stop_t_s=float(fst[F_STOP_T]),
        stop_xy_m=(float(fst[F_STOP_X]), float(fst[F_STOP_Y])),
        wall_s=wall,
    )
