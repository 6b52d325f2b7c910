"""Inner-loop kernels of the rigid body: written once in plain float code, compiled by numba.

numba compiles these functions on first use and caches the machine code next to this file.
``warm_up()`` forces the compilation so it is not counted as simulation time.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from quadtune.core.mixer import com_torque_frd_nm

_com_torque = njit(cache=True)(com_torque_frd_nm)


# parameter vector layout of the rigid body (see RigidBody.params)
P_M, P_IXX, P_IYY, P_IZZ, P_TAU, P_RX, P_RY, P_KM, P_COM, P_DRAG, P_WIND, P_G = (
    0,
    1,
    2,
    3,
    4,
    5,
    9,
    13,
    17,
    20,
    21,
    24,
)
P_SIZE = 25


@njit(cache=True)
def rigid_rhs(x: np.ndarray, cmd: np.ndarray, p: np.ndarray) -> np.ndarray:  # pragma: no cover
    """d/dt of [pos(3), vel(3), q(4), omega(3), motor thrust(4)] (NED/FRD, SI)."""
    vx, vy, vz = x[3], x[4], x[5]
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    wp, wq, wr = x[10], x[11], x[12]
    f1, f2, f3, f4 = x[13], x[14], x[15], x[16]
    thrust = f1 + f2 + f3 + f4
    rx0, rx1, rx2, rx3 = p[5], p[6], p[7], p[8]
    ry0, ry1, ry2, ry3 = p[9], p[10], p[11], p[12]
    dx, dy, dz = _com_torque(p[P_COM : P_COM + 3], thrust)
    tx = -(ry0 * f1 + ry1 * f2 + ry2 * f3 + ry3 * f4) + dx
    ty = rx0 * f1 + rx1 * f2 + rx2 * f3 + rx3 * f4 + dy
    tz = p[13] * f1 + p[14] * f2 + p[15] * f3 + p[16] * f4 + dz
    b3x = 2.0 * (qx * qz + qw * qy)
    b3y = 2.0 * (qy * qz - qw * qx)
    b3z = 1.0 - 2.0 * (qx * qx + qy * qy)
    m = p[0]
    a = -thrust / m
    ax = a * b3x
    ay = a * b3y
    az = a * b3z + p[24]
    drag = p[20]
    if drag != 0.0:
        k = drag / m
        ax -= k * (vx - p[21])
        ay -= k * (vy - p[22])
        az -= k * (vz - p[23])
    ixx, iyy, izz = p[1], p[2], p[3]
    out = np.empty(17)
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
    tau = p[4]
    for i in range(4):
        out[13 + i] = (cmd[i] - x[13 + i]) / tau if tau > 0.0 else 0.0
    return out


@njit(cache=True)
def rigid_rk4(
    x: np.ndarray, cmd: np.ndarray, p: np.ndarray, h: float
) -> np.ndarray:  # pragma: no cover
    """One RK4 step of size h with the motor commands held; the quaternion renormalised."""
    if p[4] <= 0.0:
        x = x.copy()
        for i in range(4):
            x[13 + i] = cmd[i]
    k1 = rigid_rhs(x, cmd, p)
    k2 = rigid_rhs(x + 0.5 * h * k1, cmd, p)
    k3 = rigid_rhs(x + 0.5 * h * k2, cmd, p)
    k4 = rigid_rhs(x + h * k3, cmd, p)
    y = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    n = math.sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9])
    for i in range(6, 10):
        y[i] /= n
    return y


def warm_up() -> None:
    """Compile (or load from cache) the kernels now."""
    p = np.zeros(P_SIZE)
    p[0] = p[1] = p[2] = p[3] = 1.0
    x = np.zeros(17)
    x[6] = 1.0
    rigid_rk4(x, np.zeros(4), p, 0.001)
