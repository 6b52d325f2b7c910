"""The compiled closed loop: sensors, the law, mixer, plant and log in one numba kernel.

Nothing of the law is written here: the per-step functions of :mod:`quadtune.core` (position
law, attitude law, reference derivatives, the SE(3) baseline, limits, regions, mixer, frames)
are plain float code, registered with numba below and compiled into :func:`fly_kernel`, which
runs a whole flight with no Python per step. The curve's tape comes in as a first-class
function (:func:`quadtune.sim.engine.compiled_tape`), so the loop is compiled once (and cached
on disk) for every curve. The arrays' layout is in :mod:`quadtune.sim.layout`; the Python side
that fills them is :mod:`quadtune.sim.engine`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit, types
from numba.extending import register_jitable

from quadtune.core import (
    attitude,
    frames,
    limits,
    mixer,
    movement,
    position,
    refderiv,
    se3,
    trajectory,
)
from quadtune.sim import jitcache, kernels
from quadtune.sim.layout import (
    F_ATT,
    F_ATT_NEXT,
    F_CMD,
    F_CTRL,
    F_D,
    F_DD,
    F_ERR,
    F_FOOT,
    F_GUST,
    F_OMLAST,
    F_POSC,
    F_PREV,
    F_PV,
    F_PV_NEXT,
    F_QLAST,
    F_REF,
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
    S_ATT_COUNT,
    S_ATT_HEAD,
    S_ATT_K,
    S_GUST_K,
    S_HAS_PREV,
    S_PV_COUNT,
    S_PV_HEAD,
    S_PV_K,
    S_ROWS,
    S_SAT,
    S_STATUS,
    STATUS_GRAD,
)

jitcache.drop_stale()  # numba keys a cached kernel on its own file alone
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
def fly_kernel(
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
