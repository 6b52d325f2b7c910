"""The compiled closed loop: sensors, the law, mixer, plant and log in one numba kernel.

Nothing of the law is written here: the per-step functions of :mod:`quadtune.core` (position
law, attitude law, reference derivatives, the SE(3) baseline, limits, regions, mixer, frames)
are plain float code, registered with numba below and compiled into :func:`fly_kernel`, which
runs a whole flight with no Python per step. The curve's tape comes in as a first-class
function (:func:`quadtune.sim.compiled_run.compiled_tape`), so the loop is compiled once (and
cached on disk) for every curve. The records it reads and writes are declared in
:mod:`quadtune.sim.compiled_records` and read here by field name; the Python side that fills
them is :mod:`quadtune.sim.compiled_run`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import from_dtype, njit, types
from numba.extending import register_jitable

from quadtune.core import (
    attitude,
    frames,
    lawparams,
    limits,
    mixer,
    movement,
    position,
    refderiv,
    se3,
    trajectory,
)
from quadtune.sim import jitcache, plant_kernels
from quadtune.sim.compiled_records import LIMITS, LOG, PARAMS, STATE, STATUS_GRAD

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
    plant_kernels.thesis_state_s,
    plant_kernels.thesis_input_s,
    plant_kernels.noisy_quat_s,
    plant_kernels.divergence_code,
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


def _records(dtype: np.dtype) -> Any:
    """The numba type of a C-contiguous 1-d array of records of ``dtype``."""
    return types.Array(from_dtype(dtype), 1, "C")


_FLY_SIG = types.void(
    _records(PARAMS),  # one record: the flight's parameters
    _records(plant_kernels.RIGID_BODY),  # one record: the rigid body (wind updated in place)
    _records(plant_kernels.THESIS_BODY),  # one record: the thesis model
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
    _records(LOG),  # the log's rows
    _records(LIMITS),  # one record: the limit counters
    _records(STATE),  # one record: the loop's state
)


@njit(**_JIT)
def _sample(
    t: float,
    true: np.ndarray,
    period: float,
    delay: float,
    hist: np.ndarray,
    noise: np.ndarray,
    sensor: Any,
    out: np.ndarray,
) -> None:
    """One sample of a sensor (a SENSOR record): the true value at t (delayed, noisy) into
    ``out``."""
    n = true.shape[0]
    k = sensor.k
    m = noise.shape[0]
    if delay > 0.0:
        c = sensor.count
        hist[c, 0] = t
        for j in range(n):
            hist[c, 1 + j] = true[j]
        sensor.count = c + 1
        h = sensor.head
        while c + 1 - h > 1 and hist[h + 1, 0] <= t - delay + 1e-12:
            h += 1
        sensor.head = h
        for j in range(n):
            out[j] = hist[h, 1 + j] + noise[k % m, j] if m > 0 else hist[h, 1 + j]
    else:
        for j in range(n):
            out[j] = true[j] + noise[k % m, j] if m > 0 else true[j]
    sensor.k = k + 1
    sensor.next_t_s += period


@njit(**_JIT)
def _sense(
    t: float,
    p: Any,
    truth: np.ndarray,
    pv_noise: np.ndarray,
    att_noise: np.ndarray,
    ang_noise: np.ndarray,
    pv_hist: np.ndarray,
    att_hist: np.ndarray,
    st: Any,
) -> None:
    """Sample whichever sensor is due at t (s) from the true state."""
    if t + 1e-12 >= st.pv_sensor.next_t_s:
        _sample(t, truth[0:6], p.pv_period_s, p.pv_delay_s, pv_hist, pv_noise, st.pv_sensor, st.pv)
    if t + 1e-12 >= st.att_sensor.next_t_s:
        k = st.att_sensor.k
        _sample(
            t,
            truth[6:13],
            p.att_period_s,
            p.att_delay_s,
            att_hist,
            att_noise,
            st.att_sensor,
            st.att,
        )
        m = ang_noise.shape[0]
        if m > 0:
            a = ang_noise[k % m]
            att = st.att
            q = plant_kernels.noisy_quat_s(att[0], att[1], att[2], att[3], a[0], a[1], a[2])
            for j in range(4):
                att[j] = q[j]


@njit(**_JIT)
def _position(
    t: float,
    p: Any,
    rows: np.ndarray,
    verts: np.ndarray,
    fout: np.ndarray,
    lim: Any,
    st: Any,
) -> bool:
    """The position law at ``st.posc`` with f's tape there in ``fout``: False where
    grad f = 0."""
    posc = st.posc
    x, y, d = posc[0], posc[1], posc[2]
    vx, vy, vd = posc[3], posc[4], posc[5]
    f, fx, fy, fxx, fxy, fyy = fout[0], fout[1], fout[2], fout[3], fout[4], fout[5]
    gn = math.hypot(fx, fy)
    if not position.gradient_usable(gn):
        st.stop_xy_m[0], st.stop_xy_m[1] = x, y
        return False
    z_ref, v_ref = movement.region_refs(x, y, rows, verts, p.z_ref_m, p.v_ref_m_s)
    ax, ay, ad, tx, ty, _, _, _, _ = position.structural_accel(
        x, y, d, vx, vy, vd, f, fx, fy, fxx, fxy, fyy, gn, z_ref, v_ref, p.law
    )
    yaw = math.atan2(ty, tx) if p.yaw.tangent else p.yaw.fixed_rad
    thrust, roll, pitch, vertical, tilt, over = position.attitude_from_accel(
        ax, ay, ad, yaw, p.limits
    )
    _count_limits(lim, vertical, tilt, over, t, p.ctrl_dt_s)
    st.ctrl[3] = thrust
    st.ref[0], st.ref[1], st.ref[2] = roll, pitch, yaw
    return True


@njit(**_JIT)
def _predict(p: Any, st: Any) -> None:
    """The position and velocity the law flies on into ``st.posc``: the measurement, predicted
    forward by controller.position_delay_s (structural law) with the last attitude and thrust."""
    pv = st.pv
    x, y, d = pv[0], pv[1], pv[2]
    vx, vy, vd = pv[3], pv[4], pv[5]
    if p.position_delay_s > 0.0 and not p.se3:
        ql, om = st.q_last, st.omega_last
        q = (ql[0], ql[1], ql[2], ql[3])
        acc, _ = refderiv.thrust_motion(
            q, (om[0], om[1], om[2]), st.thrust_last, 0.0, p.limits.mass_kg
        )
        (x, y, d), (vx, vy, vd) = refderiv.predict_motion(
            (x, y, d), (vx, vy, vd), acc, p.position_delay_s
        )
    posc = st.posc
    posc[0], posc[1], posc[2] = x, y, d
    posc[3], posc[4], posc[5] = vx, vy, vd


@njit(**_JIT)
def _law(
    t: float,
    p: Any,
    rows: np.ndarray,
    verts: np.ndarray,
    fout: np.ndarray,
    f4: np.ndarray,
    lim: Any,
    st: Any,
) -> bool:
    """One control step of the selected law, its tapes evaluated: controls in ``st.ctrl``;
    False where grad f = 0."""
    if p.se3:
        _se3(t, p, rows, verts, fout, lim, st)
        return True
    if not _position(t, p, rows, verts, fout, lim, st):
        return False
    for j in range(4):  # the controller's attitude and rates, as it saw them
        st.q_last[j] = st.att[j]
    for j in range(3):
        st.omega_last[j] = st.att[4 + j]
    _attitude(p, f4, rows, verts, st)
    st.thrust_last = st.ctrl[3]
    return True


@njit(**_JIT)
def _vec3(a: np.ndarray) -> tuple[float, float, float]:
    return (a[0], a[1], a[2])


@njit(**_JIT)
def _se3(
    t: float,
    p: Any,
    rows: np.ndarray,
    verts: np.ndarray,
    fout: np.ndarray,
    lim: Any,
    st: Any,
) -> None:
    """The SE(3) baseline on the held measurements (Se3Controller.get_controls), with f's
    tape in ``fout`` at the foot ``st.foot``."""
    pv, att = st.pv, st.att
    pos = (pv[0], pv[1], pv[2])
    vel = (pv[3], pv[4], pv[5])
    qx, qy = st.foot[0], st.foot[1]
    z_ref, v_ref = movement.region_refs(qx, qy, rows, verts, p.z_ref_m, p.v_ref_m_s)
    x_d, v_d, a_d, yaw = se3.path_reference(
        qx, qy, fout[1], fout[2], fout[3], fout[4], fout[5], z_ref, v_ref, p.law.sigma,
        p.yaw.tangent, p.yaw.fixed_rad,
    )  # fmt: skip
    a_vec, vertical, tilt, over = se3.force_command(
        pos, vel, x_d, v_d, a_d, _vec3(p.se3_kx), _vec3(p.se3_kv), p.se3_limits
    )
    _count_limits(lim, vertical, tilt, over, t, p.ctrl_dt_s)
    r = se3.attitude_command(
        a_vec,
        yaw,
        (att[0], att[1], att[2], att[3]),
        (att[4], att[5], att[6]),
        _vec3(p.se3_kr),
        _vec3(p.se3_kw),
        _vec3(p.inertia_kg_m2),
        _vec3(p.trim_frd_nm),
        p.se3_limits.max_thrust_n,
    )
    ctrl, ref = st.ctrl, st.ref
    ctrl[0], ctrl[1], ctrl[2], ctrl[3] = r[0], r[1], r[2], r[3]
    ref[0], ref[1], ref[2] = r[4], r[5], r[6]


@njit(**_JIT)
def _count_limits(lim: Any, vertical: bool, tilt: bool, over: bool, t: float, dt: float) -> None:
    """Step the three limit counters (a LIMITS record)."""
    _record(lim.vertical, vertical, t, dt)
    _record(lim.tilt, tilt, t, dt)
    _record(lim.thrust, over, t, dt)


@njit(**_JIT)
def _record(c: Any, active: bool, t: float, dt: float) -> None:
    """Step one limit counter (a COUNTER record)."""
    was = c.active
    if active or was:
        r = limits.limit_step(
            c.steps, c.time_s, c.episodes, c.first_t_s, c.last_t_s, was, active, t, dt
        )
        c.steps, c.time_s, c.episodes, c.first_t_s, c.last_t_s = r
        c.active = active


@njit(**_JIT)
def _attitude(
    p: Any,
    f4: np.ndarray,
    rows: np.ndarray,
    verts: np.ndarray,
    st: Any,
) -> None:
    """The attitude law on the held measurement and the latest reference: torques in
    ``st.ctrl``."""
    att = st.att
    euler = frames.euler_from_quat_s(att[0], att[1], att[2], att[3])
    omega = (att[4], att[5], att[6])
    ref = _vec3(st.ref)
    dt = p.ctrl_dt_s
    if p.analytic:
        _ref_derivatives(p, f4, rows, verts, st)
    elif p.filtered and dt > 0.0:
        if st.has_prev:
            a = dt / (p.tau_s + dt)
            d, dd = attitude.filter_ref_derivatives(
                ref, _vec3(st.ref_prev), _vec3(st.ref_d), _vec3(st.ref_dd), a, dt
            )
            st.ref_d[0], st.ref_d[1], st.ref_d[2] = d
            st.ref_dd[0], st.ref_dd[1], st.ref_dd[2] = dd
        st.has_prev = True
        st.ref_prev[0], st.ref_prev[1], st.ref_prev[2] = ref
    r = attitude.attitude_torque(
        euler,
        omega,
        ref,
        _vec3(st.ref_d),
        _vec3(st.ref_dd),
        p.att_gains,
        _vec3(p.inertia_kg_m2),
        _vec3(p.trim_frd_nm),
    )
    st.ctrl[0], st.ctrl[1], st.ctrl[2] = r[0], r[1], r[2]
    st.att_err[0], st.att_err[1], st.att_err[2] = r[3], r[4], r[5]


@njit(**_JIT)
def _ref_derivatives(
    p: Any,
    f4: np.ndarray,
    rows: np.ndarray,
    verts: np.ndarray,
    st: Any,
) -> None:
    """The analytic reference derivatives (core.refderiv, along the thrust's motion) into
    ``st.ref_d`` and ``st.ref_dd``, as PositionController.reference_derivatives gives them
    (the 4th-order tape at ``st.posc`` in ``f4``)."""
    posc = st.posc
    x, y = posc[0], posc[1]
    d = (f4[0], f4[1], f4[2], f4[3], f4[4], f4[5], f4[6], f4[7], f4[8], f4[9], f4[10], f4[11],
         f4[12], f4[13], f4[14])  # fmt: skip
    z_ref, v_ref = movement.region_refs(x, y, rows, verts, p.z_ref_m, p.v_ref_m_s)
    law = p.law
    a_lat = law.a_lat_max_m_s2 if law.adaptive_speed else 0.0
    refs = lawparams.LawRefs(z_ref, v_ref, law.sigma, a_lat)
    pos = (posc[0], posc[1], posc[2])
    vel = (posc[3], posc[4], posc[5])
    ql, om = st.q_last, st.omega_last
    q = (ql[0], ql[1], ql[2], ql[3])
    omega = (om[0], om[1], om[2])
    thrust, mass = st.ctrl[3], p.limits.mass_kg
    acc, _ = refderiv.thrust_motion(q, omega, thrust, 0.0, mass)
    rate = refderiv.thrust_rate(d, pos, vel, acc, refs, law.gains, p.limits)
    acc, jerk = refderiv.thrust_motion(q, omega, thrust, rate, mass)
    r = refderiv.reference_angle_derivatives(
        d, pos, vel, acc, jerk, refs, law.gains, p.limits, p.yaw
    )
    st.ref_d[0], st.ref_d[1], st.ref_d[2] = r[0], r[1], r[2]
    st.ref_dd[0], st.ref_dd[1], st.ref_dd[2] = r[3], r[4], r[5]


@njit(**_JIT)
def _actuate(p: Any, u: np.ndarray, st: Any) -> None:
    """Controls to motor thrusts (rigid body: the mixer) or to the thesis model's inputs."""
    ctrl = st.ctrl
    tx, ty, tz, thrust = ctrl[0], ctrl[1], ctrl[2], ctrl[3]
    if p.thesis:
        com = p.com_xy_frd_m
        u[0], u[1], u[2], u[3] = plant_kernels.thesis_input_s(tx, ty, tz, thrust, com[0], com[1])
        return
    c = p.mixer_cols
    cols = (
        (c[0, 0], c[0, 1], c[0, 2], c[0, 3]),
        (c[1, 0], c[1, 1], c[1, 2], c[1, 3]),
        (c[2, 0], c[2, 1], c[2, 2], c[2, 3]),
        (c[3, 0], c[3, 1], c[3, 2], c[3, 3]),
    )
    m0, m1, m2, m3, sat = mixer.mix_s(tx, ty, tz, thrust, cols, p.f_max_n)
    st.cmd[0], st.cmd[1], st.cmd[2], st.cmd[3] = m0, m1, m2, m3
    if sat:
        st.sat_steps += 1


@njit(**_JIT)
def _gust(p: Any, body: np.ndarray, kicks: np.ndarray, st: Any) -> None:
    """Step the gusts by one control period; the wind (NED, m/s) into the body's parameters."""
    m = kicks.shape[0]
    if m == 0:
        return
    k = min(st.gust_k, m - 1)
    gust = st.gust_ned_m_s
    for j in range(3):
        gust[j] = gust[j] * p.gust_decay + kicks[k, j]
        body[0].wind_ned_m_s[j] = p.wind_mean_ned_m_s[j] + gust[j]
    st.gust_k += 1


@njit(**_JIT)
def _read(x: np.ndarray, thesis: bool, truth: np.ndarray) -> None:
    """The true (pos, vel, q, omega) of the plant's state into truth[0:13]."""
    if thesis:
        pos, vel, q, om = plant_kernels.thesis_state_s(x)
        truth[0], truth[1], truth[2] = pos
        truth[3], truth[4], truth[5] = vel
        truth[6], truth[7], truth[8], truth[9] = q
        truth[10], truth[11], truth[12] = om
    else:
        for j in range(13):
            truth[j] = x[j]


@njit(**_JIT)
def _log_row(t: float, truth: np.ndarray, log: np.ndarray, st: Any) -> None:
    row = log[st.rows]
    row.t_s = t
    for j in range(3):
        row.pos_ned_m[j] = truth[j]
        row.vel_ned_m_s[j] = truth[3 + j]
        row.omega_frd_rad_s[j] = truth[10 + j]
        row.euler_ref_rad[j] = st.ref[j]
        row.torque_frd_nm[j] = st.ctrl[j]
        row.att_err_rad[j] = st.att_err[j]
    for j in range(4):
        row.q_ned_frd[j] = truth[6 + j]
        row.motor_thrust_n[j] = st.cmd[j]
    row.thrust_n = st.ctrl[3]
    st.rows += 1


@njit(**_JIT)
def _advance(
    x: np.ndarray,
    p: Any,
    body: np.ndarray,
    tp: np.ndarray,
    u: np.ndarray,
    cmd: np.ndarray,
    work: np.ndarray,
    st: Any,
) -> None:
    """The plant's state after one step dt with the commands held (in place)."""
    if p.thesis:
        x[:] = plant_kernels.thesis_rk4(x, u, tp, p.dt_s)
        return
    f = p.f_max_n
    for j in range(4):
        v = st.cmd[j]
        cmd[j] = 0.0 if v < 0.0 else (f if v > f else v)
    plant_kernels.rigid_rk4_into(x, cmd, body[0], p.dt_s, work)


@njit(_FLY_SIG, **_JIT)
def fly_kernel(
    params: np.ndarray,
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
    limits_: np.ndarray,
    state: np.ndarray,
) -> None:
    """A whole flight: see quadtune.sim.simulate for the time base; results in log, limits_
    and state."""
    p, lim, st = params[0], limits_[0], state[0]
    dt, n_steps = p.dt_s, p.n_steps
    ctrl_every, log_every = p.ctrl_every, p.log_every
    thesis = p.thesis
    truth, fout, u, cmd = np.zeros(13), np.zeros(6), np.zeros(4), np.zeros(4)
    f4 = np.zeros(15)
    work = np.zeros((5, 17))
    if thesis:
        u[0], u[1], u[2], u[3] = plant_kernels.thesis_input_s(
            0.0, 0.0, 0.0, p.hover_n, p.com_xy_frd_m[0], p.com_xy_frd_m[1]
        )
    x = x0.copy()
    for i in range(n_steps + 1):
        t = i * dt
        _read(x, thesis, truth)
        code = plant_kernels.divergence_code(
            truth[0], truth[1], truth[2], truth[6], truth[7], truth[8], truth[9], p.bound_m
        )
        if code != 0:
            st.status, st.stop_t_s = code, t
            break
        if i < n_steps:
            _sense(t, p, truth, pv_noise, att_noise, ang_noise, pv_hist, att_hist, st)
            if i % ctrl_every == 0:
                _gust(p, body, kicks, st)
                _predict(p, st)
                # the tapes are called here, not in the helpers: a first-class function
                # passed on to another compiled function costs ~50x a direct call
                pn, pe = st.posc[0], st.posc[1]
                tape(pn, pe, tc, fout)
                if p.se3:
                    foot = st.foot
                    foot[0], foot[1] = se3.path_foot(pn, pe, fout[0], fout[1], fout[2])
                    tape(foot[0], foot[1], tc, fout)
                elif p.analytic:
                    tape4(pn, pe, tc4, f4)
                if not _law(t, p, rows, verts, fout, f4, lim, st):
                    st.status, st.stop_t_s = STATUS_GRAD, t
                    break
                _actuate(p, u, st)
        if i % log_every == 0:
            _log_row(t, truth, log, st)
        if i == n_steps:
            break
        _advance(x, p, body, tp, u, cmd, work, st)
