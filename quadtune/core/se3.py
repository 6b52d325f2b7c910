"""The SE(3) geometric baseline's per-step math (Lee, Leok & McClamroch 2010) as plain floats.

:class:`quadtune.core.controller.Se3Controller` calls these functions, and the simulator's
compiled loop compiles the same ones. NED/FRD, SI units; vectors are tuples.

One control step: the reference point is one Newton step from the vehicle onto f = 0
(:func:`path_foot`); there the path gives the desired position, velocity (v_ref along the
tangent) and centripetal acceleration (:func:`path_reference`); the force command is a PD law
on the errors plus gravity and feed-forward, limited like the structural law's
(:func:`force_command`); the thrust and torque follow from the attitude error on SO(3)
(:func:`attitude_command`).
"""

from __future__ import annotations

import math

from quadtune.core.frames import euler_from_quat_s, quat_from_dcm_s
from quadtune.core.lawparams import VehicleLimits
from quadtune.core.params import G_M_S2
from quadtune.core.trajectory import level_curvature

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


def path_foot(x: float, y: float, f: float, fx: float, fy: float) -> tuple[float, float]:
    """One Newton step from (x, y) (north, east; m) towards f = 0, along grad f."""
    g2 = fx * fx + fy * fy
    return x - f * fx / g2, y - f * fy / g2


def path_reference(
    qx: float,
    qy: float,
    fx: float,
    fy: float,
    fxx: float,
    fxy: float,
    fyy: float,
    z_ref: float,
    v_ref: float,
    sigma: float,
    yaw_tangent: bool,
    yaw_fixed_rad: float,
) -> tuple[Vec3, Vec3, Vec3, float]:
    """(x_d, v_d, a_d, yaw_d) at the foot (qx, qy) with f's derivatives there (NED; m, m/s,
    m/s^2, rad): v_ref along the tangent, the level curve's centripetal acceleration."""
    gn = math.sqrt(fx * fx + fy * fy)
    tx, ty = -sigma * fy / gn, sigma * fx / gn
    kappa_signed = level_curvature(fx, fy, fxx, fxy, fyy)
    # centripetal acceleration points against grad f where the level set bends away from it
    nx, ny = fx / gn, fy / gn
    acc = -kappa_signed * v_ref * v_ref
    yaw = math.atan2(ty, tx) if yaw_tangent else yaw_fixed_rad
    return (qx, qy, -z_ref), (tx * v_ref, ty * v_ref, 0.0), (nx * acc, ny * acc, 0.0), yaw


def force_command(
    pos: Vec3,
    vel: Vec3,
    x_d: Vec3,
    v_d: Vec3,
    a_d: Vec3,
    kx: Vec3,
    kv: Vec3,
    lim: VehicleLimits,
) -> tuple[Vec3, bool, bool, bool]:
    """The force command (N, NED) and whether the vertical floor, the tilt cap and the thrust
    cap were active. ``kx``, ``kv``: gains times mass (N/m, N s/m); ``lim``: the mass and
    limits."""
    m, min_vertical_n = lim.mass_kg, lim.min_vertical_n
    tan_tilt, max_thrust_n = lim.tan_tilt_max, lim.max_thrust_n
    a0 = -kx[0] * (pos[0] - x_d[0]) - kv[0] * (vel[0] - v_d[0]) - m * G_M_S2 * 0.0
    a1 = -kx[1] * (pos[1] - x_d[1]) - kv[1] * (vel[1] - v_d[1]) - m * G_M_S2 * 0.0
    a2 = -kx[2] * (pos[2] - x_d[2]) - kv[2] * (vel[2] - v_d[2]) - m * G_M_S2 * 1.0
    a0, a1, a2 = a0 + m * a_d[0], a1 + m * a_d[1], a2 + m * a_d[2]
    vertical = a2 > -min_vertical_n
    if vertical:
        a2 = -min_vertical_n
    h = math.hypot(a0, a1)
    h_max = -a2 * tan_tilt
    tilt = h > h_max
    if tilt:
        a0, a1 = a0 * (h_max / h), a1 * (h_max / h)
    over = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2) > max_thrust_n
    return (a0, a1, a2), vertical, tilt, over


def _cross(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def attitude_command(
    a_vec: Vec3,
    yaw_d: float,
    q: Quat,
    omega: Vec3,
    kr: Vec3,
    kw: Vec3,
    inertia: Vec3,
    trim: Vec3,
    max_thrust_n: float,
) -> tuple[float, float, float, float, float, float, float]:
    """(torque x, y, z (N m, FRD), thrust (N), desired roll, pitch, yaw (rad)) for the force
    command, the desired yaw, the attitude q_ned_frd and body rates (rad/s)."""
    n = math.sqrt(a_vec[0] * a_vec[0] + a_vec[1] * a_vec[1] + a_vec[2] * a_vec[2])
    b3 = (-a_vec[0] / n, -a_vec[1] / n, -a_vec[2] / n)
    b2 = _cross(b3, (math.cos(yaw_d), math.sin(yaw_d), 0.0))
    n2 = math.sqrt(b2[0] * b2[0] + b2[1] * b2[1] + b2[2] * b2[2])
    b2 = (b2[0] / n2, b2[1] / n2, b2[2] / n2)
    b1 = _cross(b2, b3)  # r_d = [b1 b2 b3] (columns)
    w, x, y, z = q
    r = (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )
    thrust = -(a_vec[0] * r[0][2] + a_vec[1] * r[1][2] + a_vec[2] * r[2][2])
    d = ((b1[0], b2[0], b3[0]), (b1[1], b2[1], b3[1]), (b1[2], b2[2], b3[2]))
    # e_R = vee(0.5 (R_d^T R - R^T R_d)): (M21, M02, M10) of M = R_d^T R, antisymmetrised
    m21 = d[0][2] * r[0][1] + d[1][2] * r[1][1] + d[2][2] * r[2][1]
    m12 = d[0][1] * r[0][2] + d[1][1] * r[1][2] + d[2][1] * r[2][2]
    m02 = d[0][0] * r[0][2] + d[1][0] * r[1][2] + d[2][0] * r[2][2]
    m20 = d[0][2] * r[0][0] + d[1][2] * r[1][0] + d[2][2] * r[2][0]
    m10 = d[0][1] * r[0][0] + d[1][1] * r[1][0] + d[2][1] * r[2][0]
    m01 = d[0][0] * r[0][1] + d[1][0] * r[1][1] + d[2][0] * r[2][1]
    e_r = (0.5 * (m21 - m12), 0.5 * (m02 - m20), 0.5 * (m10 - m01))
    iw = (inertia[0] * omega[0], inertia[1] * omega[1], inertia[2] * omega[2])
    gyro = _cross(omega, iw)
    torque = (
        -kr[0] * e_r[0] - kw[0] * omega[0] + gyro[0] + trim[0],
        -kr[1] * e_r[1] - kw[1] * omega[1] + gyro[1] + trim[1],
        -kr[2] * e_r[2] - kw[2] * omega[2] + gyro[2] + trim[2],
    )
    qd = quat_from_dcm_s(d[0][0], d[0][1], d[0][2], d[1][0], d[1][1], d[1][2], d[2][0], d[2][1],
                         d[2][2])  # fmt: skip
    roll, pitch, yaw = euler_from_quat_s(qd[0], qd[1], qd[2], qd[3])
    thrust = min(max(thrust, 0.0), max_thrust_n)
    return torque[0], torque[1], torque[2], thrust, roll, pitch, yaw
