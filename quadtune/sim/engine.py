"""The compiled closed loop: sensors, the structural law, mixer, plant and log in one kernel.

Nothing of the law is written here: the per-step functions of :mod:`quadtune.core` (position
law, attitude law, limits, regions, mixer, frames) are plain float code, registered with numba
below and compiled into :func:`_fly`, which runs a whole flight with no Python per step. The
curve's tape is generated as source from the validated expression tree
(:func:`quadtune.core.expr.tape_source`) and compiled once per formula structure; its
constants are an argument, so a sweep over a radius compiles it once. The kernel takes the tape
as a first-class function, so it is compiled once (and cached on disk) for every curve.

Covered: the rigid-body and thesis models with the structural controller (every
``ref_derivatives`` option, the analytic one with its 4th-order tape, and the position-delay
prediction) and the SE(3) baseline (:mod:`quadtune.core.se3`), every sensor option (noise,
delay, rates), wind with gusts. The ideal inner loop, which evaluates the law inside every RK4
stage, flies the Python loop (:func:`supported` says which).
"""

from __future__ import annotations

import hashlib
import math
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit, types
from numba.extending import register_jitable

from quadtune.core import (
    attitude,
    expr,
    frames,
    limits,
    mixer,
    movement,
    position,
    refderiv,
    se3,
    trajectory,
)
from quadtune.core.attitude import AttitudeController
from quadtune.core.controller import Se3Controller, TrajectoryController
from quadtune.core.limits import LimitCounter
from quadtune.core.mixer import Mixer
from quadtune.core.params import G_M_S2, Scenario
from quadtune.core.trajectory import Curve, derivative_nodes
from quadtune.sim import kernels
from quadtune.sim.plant import RigidBody, ThesisModel


def _drop_stale_cache() -> None:
    """numba keys a cached kernel on its own file alone, so the kernels compiled from core's
    functions are dropped from the cache whenever one of those sources changed."""
    deps = (frames, movement, limits, position, attitude, mixer, refderiv, se3, trajectory, kernels)
    try:
        digest = hashlib.sha256(b"".join(Path(str(m.__file__)).read_bytes() for m in deps))
        cache = Path(__file__).parent / "__pycache__"
        stamp = cache / "engine.sources.sha256"
        if stamp.is_file() and stamp.read_text() == digest.hexdigest():
            return
        for pattern in ("engine.*.nb[ic]", "kernels.*.nb[ic]"):
            for f in cache.glob(pattern):
                f.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:  # a read-only install: its sources do not change either
        pass


_drop_stale_cache()
for _fn in (
    frames.wrap_pi_s,
    frames.euler_from_quat_s,
    frames.quat_from_euler_s,
    movement._inside,
    movement.region_refs,
    limits.limit_step,
    position.gradient_usable,
    position.structural_accel,
    position.attitude_from_accel,
    attitude.filter_ref_derivatives,
    attitude.attitude_torque,
    mixer.mix_s,
    mixer._mix_saturated,
    mixer._yaw_fraction,
    kernels.thesis_state_s,
    kernels.thesis_input_s,
    kernels.noisy_quat_s,
    kernels.divergence_code,
    frames.quat_from_dcm_s,
    frames.quat_multiply_s,
    trajectory.level_curvature,
    se3.path_foot,
    se3.path_reference,
    se3.force_command,
    se3._cross,
    se3.attitude_command,
    *refderiv.SCALAR_FUNCTIONS,
):
    register_jitable(_fn)

_JIT: dict[str, Any] = {"cache": True, "error_model": "numpy", "nogil": True}
TAPE_SIG = types.void(types.float64, types.float64, types.float64[::1], types.float64[::1])

# scalar parameters of a run: the vector ``p`` of _fly (index, and how many entries)
I_DT = 0
I_NSTEPS = 1
I_CTRL_EVERY = 2
I_LOG_EVERY = 3
I_BOUND = 4
I_CTRL_DT = 5
I_THESIS = 6
I_LAW = 7  # 8: PositionController.law()
I_ATT_LIM = 15  # 4: PositionController.attitude_limits()
I_YAW_TANGENT = 19
I_YAW_FIXED = 20
I_Z_REF = 21
I_V_REF = 22
I_ATT_GAINS = 23  # 6: AttitudeController.gains()
I_INERTIA = 29  # 3
I_TRIM = 32  # 3
I_FILTERED = 35
I_TAU = 36
I_COLS = 37  # 16: the mixer's rows of B^-1
I_FMAX = 53
I_PV_PERIOD = 54
I_PV_DELAY = 55
I_ATT_PERIOD = 56
I_ATT_DELAY = 57
I_GUST_DECAY = 58
I_WIND_MEAN = 59  # 3
I_COM = 62  # 2: CoM offset x, y (thesis model)
I_HOVER_N = 64
I_CMD0 = 65  # 4: initial motor thrusts
I_ANALYTIC = 69  # reference derivatives from core.refderiv
I_DELAY = 70  # controller.position_delay_s
I_SE3 = 71  # 1: the SE(3) baseline flies
I_KX, I_KV, I_KR, I_KW = 72, 75, 78, 81  # 3 each: its gains (k_x, k_v times the mass)
I_SE3_LIM = 84  # 4: Se3Controller.limits_tuple()
P_SIZE = 88

# integer state (``ist``)
S_PV_K, S_PV_HEAD, S_PV_COUNT, S_ATT_K, S_ATT_HEAD, S_ATT_COUNT = range(6)
S_GUST_K, S_HAS_PREV, S_ROWS, S_SAT, S_STATUS = range(6, 11)
S_SIZE = 11
# float state (``fst``)
F_PV_NEXT, F_ATT_NEXT = 0, 1
F_PV = 2  # 6: held position/velocity measurement
F_ATT = 8  # 7: held attitude measurement (q, omega)
F_GUST = 15  # 3
F_PREV, F_D, F_DD = 18, 21, 24  # 3 each: the reference filter
F_CTRL = 27  # 4: (u_x, u_y, u_z, thrust)
F_REF = 31  # 3
F_CMD = 34  # 4
F_ERR = 38  # 3
F_STOP_T, F_STOP_X, F_STOP_Y = 41, 42, 43
F_QLAST, F_OMLAST, F_THRUST_LAST = 44, 48, 51  # the attitude, rates, thrust the law last saw
F_POSC = 52  # 6: the position and velocity the law flew on (predicted forward by the delay)
F_FOOT = 58  # 2: the SE(3) baseline's reference point on the curve
F_SIZE = 60
STATUS_GRAD = 10  # the vehicle reached grad f = 0 (else a divergence code, or 0)
# log columns: t, pos 3, vel 3, q 4, omega 3, ref 3, thrust, torque 3, motors 4, att_err 3
LOG_WIDTH = 28
LOG_SLICES = {
    "t_s": (0, 1),
    "pos_ned_m": (1, 4),
    "vel_ned_m_s": (4, 7),
    "q_ned_frd": (7, 11),
    "omega_frd_rad_s": (11, 14),
    "euler_ref_rad": (14, 17),
    "thrust_n": (17, 18),
    "torque_frd_nm": (18, 21),
    "motor_thrust_n": (21, 25),
    "att_err_rad": (25, 28),
}

_A1 = types.float64[::1]
_A2 = types.float64[:, ::1]
_FLY_SIG = types.void(
    _A1,  # p
    _A1,  # body: rigid-body parameters (wind updated in place)
    _A1,  # thesis-model parameters
    types.FunctionType(TAPE_SIG),
    _A1,  # tape constants
    types.FunctionType(TAPE_SIG),  # the 4th-order tape (analytic reference derivatives)
    _A1,  # its constants
    _A2,  # region rows
    _A2,  # region vertices
    _A1,  # initial state
    _A2,  # position noise (n, 6) or (0, 6)
    _A2,  # attitude noise (n, 7)
    _A2,  # angle noise (n, 3)
    _A2,  # gust kicks (n, 3)
    _A2,  # position history (delay)
    _A2,  # attitude history (delay)
    _A2,  # log (rows, LOG_WIDTH)
    _A2,  # limits (3, 6): steps, time_s, episodes, first_t_s, last_t_s, active
    types.int64[::1],  # integer state
    _A1,  # float state
)
LIMIT_NAMES = ("vertical", "tilt", "thrust")


@njit(**_JIT)
def _sample(
    t: float,
    true: np.ndarray,
    period: float,
    delay: float,
    hist: np.ndarray,
    noise: np.ndarray,
    ist: np.ndarray,
    k_i: int,
    head_i: int,
    count_i: int,
    fst: np.ndarray,
    next_i: int,
    out: int,
) -> None:
    """One sample of a sensor: the true value at t (delayed, noisy) into ``fst[out:]``."""
    n = true.shape[0]
    k = ist[k_i]
    m = noise.shape[0]
    if delay > 0.0:
        c = ist[count_i]
        hist[c, 0] = t
        for j in range(n):
            hist[c, 1 + j] = true[j]
        ist[count_i] = c + 1
        h = ist[head_i]
        while c + 1 - h > 1 and hist[h + 1, 0] <= t - delay + 1e-12:
            h += 1
        ist[head_i] = h
        for j in range(n):
            fst[out + j] = hist[h, 1 + j] + noise[k % m, j] if m > 0 else hist[h, 1 + j]
    else:
        for j in range(n):
            fst[out + j] = true[j] + noise[k % m, j] if m > 0 else true[j]
    ist[k_i] = k + 1
    fst[next_i] += period


@njit(**_JIT)
def _sense(
    t: float,
    p: np.ndarray,
    truth: np.ndarray,
    pv_noise: np.ndarray,
    att_noise: np.ndarray,
    ang_noise: np.ndarray,
    pv_hist: np.ndarray,
    att_hist: np.ndarray,
    ist: np.ndarray,
    fst: np.ndarray,
) -> None:
    """Sample whichever sensor is due at t (s) from the true state."""
    if t + 1e-12 >= fst[F_PV_NEXT]:
        _sample(
            t,
            truth[0:6],
            p[I_PV_PERIOD],
            p[I_PV_DELAY],
            pv_hist,
            pv_noise,
            ist,
            S_PV_K,
            S_PV_HEAD,
            S_PV_COUNT,
            fst,
            F_PV_NEXT,
            F_PV,
        )
    if t + 1e-12 >= fst[F_ATT_NEXT]:
        k = ist[S_ATT_K]
        _sample(
            t,
            truth[6:13],
            p[I_ATT_PERIOD],
            p[I_ATT_DELAY],
            att_hist,
            att_noise,
            ist,
            S_ATT_K,
            S_ATT_HEAD,
            S_ATT_COUNT,
            fst,
            F_ATT_NEXT,
            F_ATT,
        )
        m = ang_noise.shape[0]
        if m > 0:
            a = ang_noise[k % m]
            q = kernels.noisy_quat_s(
                fst[F_ATT], fst[F_ATT + 1], fst[F_ATT + 2], fst[F_ATT + 3], a[0], a[1], a[2]
            )
            for j in range(4):
                fst[F_ATT + j] = q[j]


@njit(**_JIT)
def _position(
    t: float,
    p: np.ndarray,
    rows: np.ndarray,
    verts: np.ndarray,
    fout: np.ndarray,
    lim: np.ndarray,
    fst: np.ndarray,
) -> bool:
    """The position law at F_POSC with f's tape there in ``fout``: False where grad f = 0."""
    x, y, d = fst[F_POSC], fst[F_POSC + 1], fst[F_POSC + 2]
    vx, vy, vd = fst[F_POSC + 3], fst[F_POSC + 4], fst[F_POSC + 5]
    f, fx, fy, fxx, fxy, fyy = fout[0], fout[1], fout[2], fout[3], fout[4], fout[5]
    gn = math.hypot(fx, fy)
    if not position.gradient_usable(gn):
        fst[F_STOP_X], fst[F_STOP_Y] = x, y
        return False
    z_ref, v_ref = movement.region_refs(x, y, rows, verts, p[I_Z_REF], p[I_V_REF])
    i = I_LAW
    law = (p[i], p[i + 1], p[i + 2], p[i + 3], p[i + 4], p[i + 5], p[i + 6], p[i + 7])
    ax, ay, ad, tx, ty, _, _, _, _ = position.structural_accel(
        x, y, d, vx, vy, vd, f, fx, fy, fxx, fxy, fyy, gn, z_ref, v_ref, law
    )
    yaw = math.atan2(ty, tx) if p[I_YAW_TANGENT] != 0.0 else p[I_YAW_FIXED]
    i = I_ATT_LIM
    thrust, roll, pitch, vertical, tilt, over = position.attitude_from_accel(
        ax, ay, ad, yaw, (p[i], p[i + 1], p[i + 2], p[i + 3])
    )
    _record(lim, 0, vertical, t, p[I_CTRL_DT])
    _record(lim, 1, tilt, t, p[I_CTRL_DT])
    _record(lim, 2, over, t, p[I_CTRL_DT])
    fst[F_CTRL + 3] = thrust
    fst[F_REF], fst[F_REF + 1], fst[F_REF + 2] = roll, pitch, yaw
    return True


@njit(**_JIT)
def _predict(p: np.ndarray, fst: np.ndarray) -> None:
    """The position and velocity the law flies on into F_POSC: the measurement, predicted
    forward by controller.position_delay_s (structural law) with the last attitude and thrust."""
    x, y, d = fst[F_PV], fst[F_PV + 1], fst[F_PV + 2]
    vx, vy, vd = fst[F_PV + 3], fst[F_PV + 4], fst[F_PV + 5]
    if p[I_DELAY] > 0.0 and p[I_SE3] == 0.0:
        q = (fst[F_QLAST], fst[F_QLAST + 1], fst[F_QLAST + 2], fst[F_QLAST + 3])
        om = (fst[F_OMLAST], fst[F_OMLAST + 1], fst[F_OMLAST + 2])
        acc, _ = refderiv.thrust_motion(q, om, fst[F_THRUST_LAST], 0.0, p[I_ATT_LIM])
        (x, y, d), (vx, vy, vd) = refderiv.predict_motion((x, y, d), (vx, vy, vd), acc, p[I_DELAY])
    fst[F_POSC], fst[F_POSC + 1], fst[F_POSC + 2] = x, y, d
    fst[F_POSC + 3], fst[F_POSC + 4], fst[F_POSC + 5] = vx, vy, vd


@njit(**_JIT)
def _law(
    t: float,
    p: np.ndarray,
    rows: np.ndarray,
    verts: np.ndarray,
    fout: np.ndarray,
    f4: np.ndarray,
    lim: np.ndarray,
    ist: np.ndarray,
    fst: np.ndarray,
) -> bool:
    """One control step of the selected law, its tapes evaluated: controls in F_CTRL; False
    where grad f = 0."""
    if p[I_SE3] != 0.0:
        _se3(t, p, rows, verts, fout, lim, fst)
        return True
    if not _position(t, p, rows, verts, fout, lim, fst):
        return False
    for j in range(7):  # the controller's attitude and rates, as it saw them
        fst[F_QLAST + j] = fst[F_ATT + j]
    _attitude(p, f4, rows, verts, ist, fst)
    fst[F_THRUST_LAST] = fst[F_CTRL + 3]
    return True


@njit(**_JIT)
def _se3(
    t: float,
    p: np.ndarray,
    rows: np.ndarray,
    verts: np.ndarray,
    fout: np.ndarray,
    lim: np.ndarray,
    fst: np.ndarray,
) -> None:
    """The SE(3) baseline on the held measurements (Se3Controller.get_controls), with f's
    tape in ``fout`` at the foot F_FOOT."""
    pos = (fst[F_PV], fst[F_PV + 1], fst[F_PV + 2])
    vel = (fst[F_PV + 3], fst[F_PV + 4], fst[F_PV + 5])
    qx, qy = fst[F_FOOT], fst[F_FOOT + 1]
    z_ref, v_ref = movement.region_refs(qx, qy, rows, verts, p[I_Z_REF], p[I_V_REF])
    x_d, v_d, a_d, yaw = se3.path_reference(
        qx, qy, fout[1], fout[2], fout[3], fout[4], fout[5], z_ref, v_ref, p[I_LAW + 5],
        p[I_YAW_TANGENT] != 0.0, p[I_YAW_FIXED],
    )  # fmt: skip
    kx, kv = (p[I_KX], p[I_KX + 1], p[I_KX + 2]), (p[I_KV], p[I_KV + 1], p[I_KV + 2])
    i = I_SE3_LIM
    a_vec, vertical, tilt, over = se3.force_command(
        pos, vel, x_d, v_d, a_d, kx, kv, (p[i], p[i + 1], p[i + 2], p[i + 3])
    )
    _record(lim, 0, vertical, t, p[I_CTRL_DT])
    _record(lim, 1, tilt, t, p[I_CTRL_DT])
    _record(lim, 2, over, t, p[I_CTRL_DT])
    r = se3.attitude_command(
        a_vec,
        yaw,
        (fst[F_ATT], fst[F_ATT + 1], fst[F_ATT + 2], fst[F_ATT + 3]),
        (fst[F_ATT + 4], fst[F_ATT + 5], fst[F_ATT + 6]),
        (p[I_KR], p[I_KR + 1], p[I_KR + 2]),
        (p[I_KW], p[I_KW + 1], p[I_KW + 2]),
        (p[I_INERTIA], p[I_INERTIA + 1], p[I_INERTIA + 2]),
        (p[I_TRIM], p[I_TRIM + 1], p[I_TRIM + 2]),
        p[i + 3],
    )
    fst[F_CTRL], fst[F_CTRL + 1], fst[F_CTRL + 2], fst[F_CTRL + 3] = r[0], r[1], r[2], r[3]
    fst[F_REF], fst[F_REF + 1], fst[F_REF + 2] = r[4], r[5], r[6]


@njit(**_JIT)
def _record(lim: np.ndarray, k: int, active: bool, t: float, dt: float) -> None:
    was = lim[k, 5] != 0.0
    if active or was:
        r = limits.limit_step(
            lim[k, 0], lim[k, 1], lim[k, 2], lim[k, 3], lim[k, 4], was, active, t, dt
        )
        lim[k, 0], lim[k, 1], lim[k, 2], lim[k, 3], lim[k, 4] = r
        lim[k, 5] = 1.0 if active else 0.0


@njit(**_JIT)
def _attitude(
    p: np.ndarray,
    f4: np.ndarray,
    rows: np.ndarray,
    verts: np.ndarray,
    ist: np.ndarray,
    fst: np.ndarray,
) -> None:
    """The attitude law on the held measurement and the latest reference: torques in F_CTRL."""
    euler = frames.euler_from_quat_s(fst[F_ATT], fst[F_ATT + 1], fst[F_ATT + 2], fst[F_ATT + 3])
    omega = (fst[F_ATT + 4], fst[F_ATT + 5], fst[F_ATT + 6])
    ref = (fst[F_REF], fst[F_REF + 1], fst[F_REF + 2])
    dt = p[I_CTRL_DT]
    if p[I_ANALYTIC] != 0.0:
        _ref_derivatives(p, f4, rows, verts, fst)
    elif p[I_FILTERED] != 0.0 and dt > 0.0:
        if ist[S_HAS_PREV] != 0:
            prev = (fst[F_PREV], fst[F_PREV + 1], fst[F_PREV + 2])
            d = (fst[F_D], fst[F_D + 1], fst[F_D + 2])
            dd = (fst[F_DD], fst[F_DD + 1], fst[F_DD + 2])
            a = dt / (p[I_TAU] + dt)
            d, dd = attitude.filter_ref_derivatives(ref, prev, d, dd, a, dt)
            fst[F_D], fst[F_D + 1], fst[F_D + 2] = d
            fst[F_DD], fst[F_DD + 1], fst[F_DD + 2] = dd
        ist[S_HAS_PREV] = 1
        fst[F_PREV], fst[F_PREV + 1], fst[F_PREV + 2] = ref
    i = I_ATT_GAINS
    gains = (p[i], p[i + 1], p[i + 2], p[i + 3], p[i + 4], p[i + 5])
    r = attitude.attitude_torque(
        euler,
        omega,
        ref,
        (fst[F_D], fst[F_D + 1], fst[F_D + 2]),
        (fst[F_DD], fst[F_DD + 1], fst[F_DD + 2]),
        gains,
        (p[I_INERTIA], p[I_INERTIA + 1], p[I_INERTIA + 2]),
        (p[I_TRIM], p[I_TRIM + 1], p[I_TRIM + 2]),
    )
    fst[F_CTRL], fst[F_CTRL + 1], fst[F_CTRL + 2] = r[0], r[1], r[2]
    fst[F_ERR], fst[F_ERR + 1], fst[F_ERR + 2] = r[3], r[4], r[5]


@njit(**_JIT)
def _ref_derivatives(
    p: np.ndarray,
    f4: np.ndarray,
    rows: np.ndarray,
    verts: np.ndarray,
    fst: np.ndarray,
) -> None:
    """The analytic reference derivatives (core.refderiv, along the thrust's motion) into
    F_D and F_DD, as PositionController.reference_derivatives gives them (the 4th-order
    tape at F_POSC in ``f4``)."""
    x, y = fst[F_POSC], fst[F_POSC + 1]
    d = (f4[0], f4[1], f4[2], f4[3], f4[4], f4[5], f4[6], f4[7], f4[8], f4[9], f4[10], f4[11],
         f4[12], f4[13], f4[14])  # fmt: skip
    z_ref, v_ref = movement.region_refs(x, y, rows, verts, p[I_Z_REF], p[I_V_REF])
    i, a = I_LAW, I_ATT_LIM
    refs = (z_ref, v_ref, p[i + 5], p[i + 7] if p[i + 6] != 0.0 else 0.0)
    gains = (p[i], p[i + 1], p[i + 4], p[i + 2], p[i + 3])
    vehicle = (p[a], p[a + 2], p[a + 1], p[a + 3])
    yaw = (p[I_YAW_TANGENT] != 0.0, p[I_YAW_FIXED])
    pos = (fst[F_POSC], fst[F_POSC + 1], fst[F_POSC + 2])
    vel = (fst[F_POSC + 3], fst[F_POSC + 4], fst[F_POSC + 5])
    q = (fst[F_QLAST], fst[F_QLAST + 1], fst[F_QLAST + 2], fst[F_QLAST + 3])
    om = (fst[F_OMLAST], fst[F_OMLAST + 1], fst[F_OMLAST + 2])
    thrust, mass = fst[F_CTRL + 3], p[a]
    acc, _ = refderiv.thrust_motion(q, om, thrust, 0.0, mass)
    rate = refderiv.thrust_rate(d, pos, vel, acc, refs, gains, vehicle)
    acc, jerk = refderiv.thrust_motion(q, om, thrust, rate, mass)
    r = refderiv.reference_angle_derivatives(d, pos, vel, acc, jerk, refs, gains, vehicle, yaw)
    fst[F_D], fst[F_D + 1], fst[F_D + 2] = r[0], r[1], r[2]
    fst[F_DD], fst[F_DD + 1], fst[F_DD + 2] = r[3], r[4], r[5]


@njit(**_JIT)
def _actuate(p: np.ndarray, u: np.ndarray, ist: np.ndarray, fst: np.ndarray) -> None:
    """Controls to motor thrusts (rigid body: the mixer) or to the thesis model's inputs."""
    tx, ty, tz, thrust = fst[F_CTRL], fst[F_CTRL + 1], fst[F_CTRL + 2], fst[F_CTRL + 3]
    if p[I_THESIS] != 0.0:
        u[0], u[1], u[2], u[3] = kernels.thesis_input_s(tx, ty, tz, thrust, p[I_COM], p[I_COM + 1])
        return
    c = I_COLS
    cols = (
        (p[c], p[c + 1], p[c + 2], p[c + 3]),
        (p[c + 4], p[c + 5], p[c + 6], p[c + 7]),
        (p[c + 8], p[c + 9], p[c + 10], p[c + 11]),
        (p[c + 12], p[c + 13], p[c + 14], p[c + 15]),
    )
    m0, m1, m2, m3, sat = mixer.mix_s(tx, ty, tz, thrust, cols, p[I_FMAX])
    fst[F_CMD], fst[F_CMD + 1], fst[F_CMD + 2], fst[F_CMD + 3] = m0, m1, m2, m3
    if sat:
        ist[S_SAT] += 1


@njit(**_JIT)
def _gust(
    p: np.ndarray, body: np.ndarray, kicks: np.ndarray, ist: np.ndarray, fst: np.ndarray
) -> None:
    """Step the gusts by one control period; the wind (NED, m/s) into the body's parameters."""
    m = kicks.shape[0]
    if m == 0:
        return
    k = min(ist[S_GUST_K], m - 1)
    for j in range(3):
        fst[F_GUST + j] = fst[F_GUST + j] * p[I_GUST_DECAY] + kicks[k, j]
        body[kernels.P_WIND + j] = p[I_WIND_MEAN + j] + fst[F_GUST + j]
    ist[S_GUST_K] += 1


@njit(**_JIT)
def _read(x: np.ndarray, thesis: bool, truth: np.ndarray) -> None:
    """The true (pos, vel, q, omega) of the plant's state into truth[0:13]."""
    if thesis:
        pos, vel, q, om = kernels.thesis_state_s(x)
        truth[0], truth[1], truth[2] = pos
        truth[3], truth[4], truth[5] = vel
        truth[6], truth[7], truth[8], truth[9] = q
        truth[10], truth[11], truth[12] = om
    else:
        for j in range(13):
            truth[j] = x[j]


@njit(**_JIT)
def _log_row(
    t: float, truth: np.ndarray, log: np.ndarray, ist: np.ndarray, fst: np.ndarray
) -> None:
    r = ist[S_ROWS]
    log[r, 0] = t
    for j in range(13):
        log[r, 1 + j] = truth[j]
    for j in range(3):
        log[r, 14 + j] = fst[F_REF + j]
    log[r, 17] = fst[F_CTRL + 3]
    for j in range(3):
        log[r, 18 + j] = fst[F_CTRL + j]
    for j in range(4):
        log[r, 21 + j] = fst[F_CMD + j]
    for j in range(3):
        log[r, 25 + j] = fst[F_ERR + j]
    ist[S_ROWS] = r + 1


@njit(**_JIT)
def _advance(
    x: np.ndarray,
    p: np.ndarray,
    body: np.ndarray,
    tp: np.ndarray,
    u: np.ndarray,
    cmd: np.ndarray,
    work: np.ndarray,
    fst: np.ndarray,
) -> None:
    """The plant's state after one step dt with the commands held (in place)."""
    if p[I_THESIS] != 0.0:
        x[:] = kernels.thesis_rk4(x, u, tp, p[I_DT])
        return
    f = p[I_FMAX]
    for j in range(4):
        v = fst[F_CMD + j]
        cmd[j] = 0.0 if v < 0.0 else (f if v > f else v)
    kernels.rigid_rk4_into(x, cmd, body, p[I_DT], work)


@njit(_FLY_SIG, **_JIT)
def _fly(
    p: np.ndarray,
    body: np.ndarray,
    tp: np.ndarray,
    tape: Any,
    tc: np.ndarray,
    tape4: Any,
    tc4: np.ndarray,
    rows: np.ndarray,
    verts: np.ndarray,
    x0: np.ndarray,
    pv_noise: np.ndarray,
    att_noise: np.ndarray,
    ang_noise: np.ndarray,
    kicks: np.ndarray,
    pv_hist: np.ndarray,
    att_hist: np.ndarray,
    log: np.ndarray,
    lim: np.ndarray,
    ist: np.ndarray,
    fst: np.ndarray,
) -> None:
    """A whole flight: see quadtune.sim.run for the time base; results in log/lim/ist/fst."""
    dt, n_steps = p[I_DT], int(p[I_NSTEPS])
    ctrl_every, log_every = int(p[I_CTRL_EVERY]), int(p[I_LOG_EVERY])
    thesis = p[I_THESIS] != 0.0
    truth, fout, u, cmd = np.zeros(13), np.zeros(6), np.zeros(4), np.zeros(4)
    f4 = np.zeros(15)
    work = np.zeros((5, 17))
    if thesis:
        u[0], u[1], u[2], u[3] = kernels.thesis_input_s(
            0.0, 0.0, 0.0, p[I_HOVER_N], p[I_COM], p[I_COM + 1]
        )
    x = x0.copy()
    for i in range(n_steps + 1):
        t = i * dt
        _read(x, thesis, truth)
        code = kernels.divergence_code(
            truth[0], truth[1], truth[2], truth[6], truth[7], truth[8], truth[9], p[I_BOUND]
        )
        if code != 0:
            ist[S_STATUS], fst[F_STOP_T] = code, t
            break
        if i < n_steps:
            _sense(t, p, truth, pv_noise, att_noise, ang_noise, pv_hist, att_hist, ist, fst)
            if i % ctrl_every == 0:
                _gust(p, body, kicks, ist, fst)
                _predict(p, fst)
                # the tapes are called here, not in the helpers: a first-class function
                # passed on to another compiled function costs ~50x a direct call
                pn, pe = fst[F_POSC], fst[F_POSC + 1]
                tape(pn, pe, tc, fout)
                if p[I_SE3] != 0.0:
                    fst[F_FOOT], fst[F_FOOT + 1] = se3.path_foot(pn, pe, fout[0], fout[1], fout[2])
                    tape(fst[F_FOOT], fst[F_FOOT + 1], tc, fout)
                elif p[I_ANALYTIC] != 0.0:
                    tape4(pn, pe, tc4, f4)
                if not _law(t, p, rows, verts, fout, f4, lim, ist, fst):
                    ist[S_STATUS], fst[F_STOP_T] = STATUS_GRAD, t
                    break
                _actuate(p, u, ist, fst)
        if i % log_every == 0:
            _log_row(t, truth, log, ist, fst)
        if i == n_steps:
            break
        _advance(x, p, body, tp, u, cmd, work, fst)


@njit(cache=True, nogil=True)
def nearest_on_polyline(poly: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Nearest points on a polyline (M, 2) to points (N, 2): bit for bit the brute-force
    search of :mod:`quadtune.core.trajectory` (same formulas, first segment on ties), but only
    segments that can be nearest are measured: one is skipped when its midpoint is farther than
    the best distance so far (from the previous point's neighbourhood) plus half its length."""
    m, n = poly.shape[0] - 1, pts.shape[0]
    ax, ay = poly[:-1, 0], poly[:-1, 1]
    abx, aby = poly[1:, 0] - ax, poly[1:, 1] - ay
    ab2 = np.maximum(abx * abx + aby * aby, 1e-300)
    mx, my = ax + 0.5 * abx, ay + 0.5 * aby
    half = 0.5 * np.sqrt(abx * abx + aby * aby)
    out = np.empty((n, 2))
    prev = 0
    for i in range(n):
        qx, qy = pts[i, 0], pts[i, 1]
        bound = np.inf
        for k in range(max(0, prev - 8), min(m, prev + 9)):
            bound = min(bound, _seg_d2(qx, qy, ax[k], ay[k], abx[k], aby[k], ab2[k])[0])
        r = math.sqrt(bound) * (1.0 + 1e-9) + 1e-12
        best, best_d2, fx, fy = 0, np.inf, np.nan, np.nan
        for k in range(m):
            dx, dy, lim = qx - mx[k], qy - my[k], r + half[k]
            if dx * dx + dy * dy > lim * lim:
                continue
            d2, x, y = _seg_d2(qx, qy, ax[k], ay[k], abx[k], aby[k], ab2[k])
            if d2 < best_d2:
                best, best_d2, fx, fy = k, d2, x, y
        if not best_d2 < np.inf:  # a NaN point: what the brute force returns
            _, fx, fy = _seg_d2(qx, qy, ax[0], ay[0], abx[0], aby[0], ab2[0])
        out[i, 0], out[i, 1] = fx, fy
        prev = best
    return out


@njit(cache=True, nogil=True)
def _seg_d2(
    qx: float, qy: float, ax: float, ay: float, abx: float, aby: float, ab2: float
) -> tuple[float, float, float]:
    t = ((qx - ax) * abx + (qy - ay) * aby) / ab2
    t = min(max(t, 0.0), 1.0) if t == t else t
    fx, fy = ax + t * abx, ay + t * aby
    return (qx - fx) ** 2 + (qy - fy) ** 2, fx, fy


# --- the Python side ------------------------------------------------------------------------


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
    _fly(p, body, tp, tape, tc, tape4, tc4, rows_a, verts_a, x0_a, _arr(noise.pos, 6),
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
