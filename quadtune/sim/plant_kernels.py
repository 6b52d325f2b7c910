"""The plant's kernels: the rigid body's and the thesis model's equations and RK4 steps,
written once in plain float code and compiled by numba, and the plain float helpers of the
plant's state that the loops share (thesis-model state and inputs, attitude noise,
divergence).

numba compiles these functions on first use and caches the machine code next to this file.
``warm_up()`` forces the compilation so it is not counted as simulation time.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from quadtune.core.frames import quat_from_euler_s, quat_multiply_s
from quadtune.core.mixer import com_torque_frd_nm

Vec3 = tuple[float, float, float]

_com_torque = njit(cache=True)(com_torque_frd_nm)


F8 = np.float64
#: The rigid body's parameters, one record (:attr:`quadtune.sim.plant.RigidBody.params`).
RIGID_BODY = np.dtype(
    [
        ("mass_kg", F8),
        ("inertia_kg_m2", F8, (3,)),
        ("motor_tau_s", F8),
        ("rotor_x_frd_m", F8, (4,)),  # rotor positions (PX4 order)
        ("rotor_y_frd_m", F8, (4,)),
        ("yaw_moment_m", F8, (4,)),  # each rotor's yaw torque per thrust, signed
        ("com_offset_frd_m", F8, (3,)),
        ("drag_n_s_m", F8),
        ("wind_ned_m_s", F8, (3,)),  # updated as the gusts change
        ("g_m_s2", F8),
    ]
)
#: The thesis model's parameters, one record (:attr:`quadtune.sim.plant.ThesisModel.params`).
THESIS_BODY = np.dtype([("mass_kg", F8), ("inertia_kg_m2", F8, (3,)), ("g_m_s2", F8)])


@njit(cache=True, nogil=True)
def rigid_rhs_into(
    x: np.ndarray, cmd: np.ndarray, b: Any, out: np.ndarray
) -> None:  # pragma: no cover
    """d/dt of [pos(3), vel(3), q(4), omega(3), motor thrust(4)] (NED/FRD, SI) into ``out``,
    for the RIGID_BODY record ``b``."""
    vx, vy, vz = x[3], x[4], x[5]
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    wp, wq, wr = x[10], x[11], x[12]
    f1, f2, f3, f4 = x[13], x[14], x[15], x[16]
    thrust = f1 + f2 + f3 + f4
    rx, ry, km = b.rotor_x_frd_m, b.rotor_y_frd_m, b.yaw_moment_m
    rx0, rx1, rx2, rx3 = rx[0], rx[1], rx[2], rx[3]
    ry0, ry1, ry2, ry3 = ry[0], ry[1], ry[2], ry[3]
    dx, dy, dz = _com_torque(b.com_offset_frd_m, thrust)
    tx = -(ry0 * f1 + ry1 * f2 + ry2 * f3 + ry3 * f4) + dx
    ty = rx0 * f1 + rx1 * f2 + rx2 * f3 + rx3 * f4 + dy
    tz = km[0] * f1 + km[1] * f2 + km[2] * f3 + km[3] * f4 + dz
    b3x = 2.0 * (qx * qz + qw * qy)
    b3y = 2.0 * (qy * qz - qw * qx)
    b3z = 1.0 - 2.0 * (qx * qx + qy * qy)
    m = b.mass_kg
    a = -thrust / m
    ax = a * b3x
    ay = a * b3y
    az = a * b3z + b.g_m_s2
    drag = b.drag_n_s_m
    if drag != 0.0:
        k = drag / m
        wind = b.wind_ned_m_s
        ax -= k * (vx - wind[0])
        ay -= k * (vy - wind[1])
        az -= k * (vz - wind[2])
    inertia = b.inertia_kg_m2
    ixx, iyy, izz = inertia[0], inertia[1], inertia[2]
    out[0] = vx
    out[1] = vy
    out[2] = vz
    out[3] = ax
    out[4] = ay
    out[5] = az
    out[6] = 0.5 * (-qx * wp - qy * wq - qz * wr)
    out[7] = 0.5 * (qw * wp + qy * wr - qz * wq)
    out[8] = 0.5 * (qw * wq - qx * wr + qz * wp)
    out[9] = 0.5 * (qw * wr + qx * wq - qy * wp)
    out[10] = (tx - (izz - iyy) * wq * wr) / ixx
    out[11] = (ty - (ixx - izz) * wp * wr) / iyy
    out[12] = (tz - (iyy - ixx) * wp * wq) / izz
    tau = b.motor_tau_s
    for i in range(4):
        out[13 + i] = (cmd[i] - x[13 + i]) / tau if tau > 0.0 else 0.0


@njit(cache=True, nogil=True)
def rigid_rhs(x: np.ndarray, cmd: np.ndarray, p: np.ndarray) -> np.ndarray:  # pragma: no cover
    """d/dt of [pos(3), vel(3), q(4), omega(3), motor thrust(4)] (NED/FRD, SI); ``p``: one
    RIGID_BODY record in an array."""
    out = np.empty(17)
    rigid_rhs_into(x, cmd, p[0], out)
    return out


@njit(cache=True, nogil=True)
def rigid_rk4_into(
    x: np.ndarray, cmd: np.ndarray, p: Any, h: float, work: np.ndarray
) -> None:  # pragma: no cover
    """One RK4 step of size h with the motor commands held, in place on x (work: (5, 17));
    the quaternion renormalised. ``p``: a RIGID_BODY record."""
    if p.motor_tau_s <= 0.0:
        for i in range(4):
            x[13 + i] = cmd[i]
    k1, k2, k3, k4, xs = work[0], work[1], work[2], work[3], work[4]
    rigid_rhs_into(x, cmd, p, k1)
    for i in range(17):
        xs[i] = x[i] + 0.5 * h * k1[i]
    rigid_rhs_into(xs, cmd, p, k2)
    for i in range(17):
        xs[i] = x[i] + 0.5 * h * k2[i]
    rigid_rhs_into(xs, cmd, p, k3)
    for i in range(17):
        xs[i] = x[i] + h * k3[i]
    rigid_rhs_into(xs, cmd, p, k4)
    h6 = h / 6.0
    for i in range(17):
        x[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    n = math.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
    for i in range(6, 10):
        x[i] /= n


@njit(cache=True, nogil=True)
def rigid_rk4(
    x: np.ndarray, cmd: np.ndarray, p: np.ndarray, h: float
) -> np.ndarray:  # pragma: no cover
    """One RK4 step of size h with the motor commands held; the quaternion renormalised.
    ``p``: one RIGID_BODY record in an array."""
    y = x.copy()
    rigid_rk4_into(y, cmd, p[0], h, np.empty((5, 17)))
    return y


@njit(cache=True)
def thesis_rhs(x: np.ndarray, u: np.ndarray, b: Any) -> np.ndarray:  # pragma: no cover
    """d/dt of the thesis's [pos, vel (NWU), Euler angles, their rates] for u = (u_x, u_y, u_z
    (FLU, N m), thrust (N)), exactly as printed (thesis 1.1.1); ``b``: a THESIS_BODY record."""
    phi, theta, psi = x[6], x[7], x[8]
    dphi, dtheta, dpsi = x[9], x[10], x[11]
    ux, uy, uz, thrust = u[0], u[1], u[2], u[3]
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    m, inertia = b.mass_kg, b.inertia_kg_m2
    ixx, iyy, izz = inertia[0], inertia[1], inertia[2]
    out = np.empty(12)
    out[0], out[1], out[2] = x[3], x[4], x[5]
    out[3] = (sp * sf + cp * cf * st) * thrust / m
    out[4] = (-cp * sf + sp * cf * st) * thrust / m
    out[5] = cf * ct * thrust / m - b.g_m_s2
    out[6], out[7], out[8] = dphi, dtheta, dpsi
    out[9] = (ux - (izz - iyy) * dtheta * dpsi) / ixx
    out[10] = (uy - (ixx - izz) * dphi * dpsi) / iyy
    out[11] = uz / izz
    return out


@njit(cache=True)
def thesis_rk4(
    x: np.ndarray, u: np.ndarray, p: np.ndarray, h: float
) -> np.ndarray:  # pragma: no cover
    """One classical RK4 step of size h of the thesis model with the inputs held; ``p``: one
    THESIS_BODY record in an array."""
    b = p[0]
    k1 = thesis_rhs(x, u, b)
    k2 = thesis_rhs(x + 0.5 * h * k1, u, b)
    k3 = thesis_rhs(x + 0.5 * h * k2, u, b)
    k4 = thesis_rhs(x + h * k3, u, b)
    return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def thesis_state_s(
    x: np.ndarray,
) -> tuple[Vec3, Vec3, tuple[float, float, float, float], Vec3]:
    """(pos, vel (NED), q_ned_frd, omega_frd) of a thesis-model state; the Euler-angle rates
    stand in for body rates. Plain float code (compiled by the closed loop)."""
    q = quat_from_euler_s(x[6], -x[7], -x[8])
    return (x[0], -x[1], -x[2]), (x[3], -x[4], -x[5]), q, (x[9], -x[10], -x[11])


def thesis_input_s(
    tx: float, ty: float, tz: float, thrust_n: float, com_x: float, com_y: float
) -> tuple[float, float, float, float]:
    """Thesis-model inputs (u_x, u_y, u_z in FLU, thrust) for FRD torques (N m) and thrust (N),
    the CoM offset's torque (r_y T, -r_x T, 0) included. Plain float code."""
    return (tx + com_y * thrust_n, -ty + -(-com_x * thrust_n), -tz + -0.0, thrust_n)


def noisy_quat_s(
    w: float, x: float, y: float, z: float, a: float, b: float, c: float
) -> tuple[float, float, float, float]:
    """q * dq(n) for a small rotation vector n = (a, b, c) (rad), renormalised. Plain float code."""
    qw, qx, qy, qz = quat_multiply_s((w, x, y, z), (1.0, a * 0.5, b * 0.5, c * 0.5))
    norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    return qw / norm, qx / norm, qy / norm, qz / norm


DIVERGED_NAN, DIVERGED_FLIP, DIVERGED_BOX = 1, 2, 3


def divergence_code(
    x: float, y: float, z: float, qw: float, qx: float, qy: float, qz: float, bound: float
) -> int:
    """0 while the state is fine, else DIVERGED_NAN, _FLIP (past 90 deg of tilt) or _BOX
    (|x|, |y| or |z| > bound, m). Plain float code."""
    b3z = 1.0 - 2.0 * (qx * qx + qy * qy)
    # one comparison chain: NaN fails every comparison, so it lands in the slow path too
    if abs(x) <= bound and abs(y) <= bound and abs(z) <= bound and b3z >= 0.0:
        return 0
    for v in (x, y, z, qw, qx, qy, qz):
        if not math.isfinite(v):
            return DIVERGED_NAN
    if b3z < 0.0:
        return DIVERGED_FLIP
    if max(abs(x), abs(y), abs(z)) > bound:
        return DIVERGED_BOX
    return 0


def warm_up() -> None:
    """Compile (or load from cache) the kernels now."""
    p = np.zeros(1, RIGID_BODY)
    p["mass_kg"], p["inertia_kg_m2"] = 1.0, 1.0
    x = np.zeros(17)
    x[6] = 1.0
    rigid_rk4(x, np.zeros(4), p, 0.001)
