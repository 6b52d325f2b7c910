"""Frames, rotations and units: the only place in quadtune where axes flip.

Internal convention (PX4's): world **NED** (x north, y east, z down), body **FRD** (x forward,
y right, z down), SI units, radians. Quaternions are scalar-first ``[w, x, y, z]`` and rotate
body vectors into the world, ``v_ned = R_ned_frd(q) @ v_frd``. Euler angles are Z-Y-X
(yaw, pitch, roll), as PX4 uses.

The thesis writes its model in a z-up frame with thrust along ``+z_b``; its equations match a
right-handed **NWU** world (x north, y west, z up) with a **FLU** body. NED and NWU differ by a
rotation of pi about north, so the conversion flips y and z of every vector, and pitch and yaw of
the Euler angles. Config files give heights positive up (``z_ref_m``); ``down_from_height``
converts.

Vectorised functions accept any leading shape (``(..., 3)``, ``(..., 4)``). Functions ending in
``_s`` are scalar fast paths (plain floats) for the simulator's inner loop; tests check that they
agree with the vectorised ones.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

F64 = NDArray[np.float64]

DEG = math.pi / 180.0

#: Names of the Z-Y-X Euler angles in the order :func:`euler_from_quat` returns them.
EULER_AXES = ("roll", "pitch", "yaw")


#: PX4's earth radius (CONSTANTS_RADIUS_OF_EARTH), m.
EARTH_RADIUS_M = 6_371_000.0


# --- units at the edges ----------------------------------------------------------------


def rad_from_deg(deg: ArrayLike) -> F64:
    """Degrees to radians."""
    return np.asarray(deg, dtype=float) * DEG


def deg_from_rad(rad: ArrayLike) -> F64:
    """Radians to degrees."""
    return np.asarray(rad, dtype=float) / DEG


def down_from_height(height_m: ArrayLike) -> F64:
    """Height above the origin (positive up, m) to NED down coordinate (m)."""
    return -np.asarray(height_m, dtype=float)


def height_from_down(down_m: ArrayLike) -> F64:
    """NED down coordinate (m) to height above the origin (positive up, m)."""
    return -np.asarray(down_m, dtype=float)


def wrap_pi(angle_rad: ArrayLike) -> F64:
    """Wrap angles to (-pi, pi]."""
    a = np.asarray(angle_rad, dtype=float)
    w = np.mod(a + math.pi, 2.0 * math.pi) - math.pi
    return np.where(w == -math.pi, math.pi, w)


def wrap_pi_s(angle_rad: float) -> float:
    """Scalar :func:`wrap_pi` (plain float code: the simulator compiles it)."""
    w = (angle_rad + math.pi) % (2.0 * math.pi)  # Python's %: fmod, then made non-negative
    if w <= 0.0:
        w += 2.0 * math.pi
    return w - math.pi


# --- NED <-> thesis (NWU / FLU) and NED <-> ENU -------------------------------------------------

_FLIP_YZ = np.array([1.0, -1.0, -1.0])


def nwu_from_ned(v_ned: ArrayLike) -> F64:
    """NED vector to the thesis's z-up NWU frame (flip y and z). Also FRD -> FLU."""
    return np.asarray(v_ned, dtype=float) * _FLIP_YZ


def ned_from_nwu(v_nwu: ArrayLike) -> F64:
    """Thesis NWU vector to NED (flip y and z). Also FLU -> FRD."""
    return np.asarray(v_nwu, dtype=float) * _FLIP_YZ


flu_from_frd = nwu_from_ned
frd_from_flu = ned_from_nwu


def euler_nwu_from_ned(euler_ned_rad: ArrayLike) -> F64:
    """Z-Y-X Euler angles of FRD-in-NED to the thesis's FLU-in-NWU angles (roll, -pitch, -yaw)."""
    return np.asarray(euler_ned_rad, dtype=float) * _FLIP_YZ


def euler_ned_from_nwu(euler_nwu_rad: ArrayLike) -> F64:
    """Thesis FLU-in-NWU Euler angles to FRD-in-NED angles (roll, -pitch, -yaw)."""
    return np.asarray(euler_nwu_rad, dtype=float) * _FLIP_YZ


_SWAP_XY_NEG_Z = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def enu_from_ned(v_ned: ArrayLike) -> F64:
    """NED vector to ENU (ROS world frame): (e, n, -d)."""
    return np.asarray(v_ned, dtype=float) @ _SWAP_XY_NEG_Z.T


def ned_from_enu(v_enu: ArrayLike) -> F64:
    """ENU vector to NED: (n, e, -u)."""
    return np.asarray(v_enu, dtype=float) @ _SWAP_XY_NEG_Z.T


# --- quaternions (scalar first) ----------------------------------------------------------------


def quat_normalize(q: ArrayLike) -> F64:
    """Unit quaternion with non-negative scalar part."""
    a = np.asarray(q, dtype=float)
    u = a / np.linalg.norm(a, axis=-1, keepdims=True)
    return np.where(u[..., :1] < 0.0, -u, u)


def quat_multiply_s(
    a: tuple[float, float, float, float], b: tuple[float, float, float, float]
) -> tuple[float, float, float, float]:
    """Hamilton product a*b of two scalar-first quaternions (plain floats, for inner loops)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_from_euler(euler_rad: ArrayLike) -> F64:
    """Z-Y-X Euler angles (roll, pitch, yaw) of FRD in NED to the quaternion q_ned_frd."""
    e = np.asarray(euler_rad, dtype=float)
    cr, sr = np.cos(e[..., 0] / 2), np.sin(e[..., 0] / 2)
    cp, sp = np.cos(e[..., 1] / 2), np.sin(e[..., 1] / 2)
    cy, sy = np.cos(e[..., 2] / 2), np.sin(e[..., 2] / 2)
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )


def quat_from_euler_s(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """Scalar :func:`quat_from_euler` (plain float code: the simulator compiles it)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def euler_from_quat(q: ArrayLike) -> F64:
    """Quaternion q_ned_frd to Z-Y-X Euler angles (roll, pitch, yaw) in rad, as PX4's Eulerf."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = np.moveaxis(q, -1, 0)
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def attitude_error_rad(euler_rad: ArrayLike, euler_ref_rad: ArrayLike) -> F64:
    """The attitude error ``E = eta - eta_ref`` (actual minus reference), every axis wrapped.

    This is the control law's E (docs/control-law.md section 4) and the one sign convention of
    every attitude error quadtune reports (``trim`` and ``analyze``): a positive pitch error
    means the nose is above the reference. Z-Y-X Euler angles (roll, pitch, yaw), rad.
    """
    return wrap_pi(np.asarray(euler_rad, dtype=float) - np.asarray(euler_ref_rad, dtype=float))


def euler_from_quat_s(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """Scalar :func:`euler_from_quat`."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    pitch = math.asin(1.0 if s > 1.0 else (-1.0 if s < -1.0 else s))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def dcm_from_quat(q: ArrayLike) -> F64:
    """Rotation matrix R_ned_frd (..., 3, 3) of a unit quaternion q_ned_frd."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = np.moveaxis(q, -1, 0)
    r = np.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ],
        axis=-1,
    )
    return r.reshape(q.shape[:-1] + (3, 3))


def ned_from_frd_s(
    q: tuple[float, float, float, float], v_frd: tuple[float, float, float]
) -> tuple[float, float, float]:
    """``R(q) v``: a body (FRD) vector in NED, for a unit q_ned_frd (plain floats)."""
    w, x, y, z = q
    a, b, c = v_frd
    return (
        (1 - 2 * (y * y + z * z)) * a + 2 * (x * y - w * z) * b + 2 * (x * z + w * y) * c,
        2 * (x * y + w * z) * a + (1 - 2 * (x * x + z * z)) * b + 2 * (y * z - w * x) * c,
        2 * (x * z - w * y) * a + 2 * (y * z + w * x) * b + (1 - 2 * (x * x + y * y)) * c,
    )


def frd_from_ned_s(
    q: tuple[float, float, float, float], v_ned: tuple[float, float, float]
) -> tuple[float, float, float]:
    """``R(q)^T v``: a NED vector in the body (FRD) frame, for a unit q_ned_frd."""
    w, x, y, z = q
    return ned_from_frd_s((w, -x, -y, -z), v_ned)


def quat_from_dcm_s(
    m00: float,
    m01: float,
    m02: float,
    m10: float,
    m11: float,
    m12: float,
    m20: float,
    m21: float,
    m22: float,
) -> tuple[float, float, float, float]:
    """Scalar :func:`quat_from_dcm` of the matrix rows (plain float code: compiled too)."""
    tr = m00 + m11 + m22
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    sign = -1.0 if q[0] / n < 0.0 else 1.0
    return sign * q[0] / n, sign * q[1] / n, sign * q[2] / n, sign * q[3] / n


def quat_from_dcm(r: ArrayLike) -> F64:
    """Unit quaternion (w >= 0) of a rotation matrix R_ned_frd (Shepperd's method)."""
    r = np.asarray(r, dtype=float)
    flat = r.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    for i, m in enumerate(flat):
        tr = m[0, 0] + m[1, 1] + m[2, 2]
        if tr > 0:
            s = 2.0 * math.sqrt(tr + 1.0)
            out[i] = [
                0.25 * s,
                (m[2, 1] - m[1, 2]) / s,
                (m[0, 2] - m[2, 0]) / s,
                (m[1, 0] - m[0, 1]) / s,
            ]
        elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
            s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
            out[i] = [
                (m[2, 1] - m[1, 2]) / s,
                0.25 * s,
                (m[0, 1] + m[1, 0]) / s,
                (m[0, 2] + m[2, 0]) / s,
            ]
        elif m[1, 1] > m[2, 2]:
            s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
            out[i] = [
                (m[0, 2] - m[2, 0]) / s,
                (m[0, 1] + m[1, 0]) / s,
                0.25 * s,
                (m[1, 2] + m[2, 1]) / s,
            ]
        else:
            s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
            out[i] = [
                (m[1, 0] - m[0, 1]) / s,
                (m[0, 2] + m[2, 0]) / s,
                (m[1, 2] + m[2, 1]) / s,
                0.25 * s,
            ]
    return quat_normalize(out.reshape(r.shape[:-2] + (4,)))


# --- Euler-angle kinematics ----------------------------------------------------------------------


def euler_rates_from_body_rates(euler_rad: ArrayLike, omega_frd_rad_s: ArrayLike) -> F64:
    """(roll, pitch, yaw) rates from body rates (p, q, r): W(roll, pitch) @ omega."""
    e = np.asarray(euler_rad, dtype=float)
    w = np.asarray(omega_frd_rad_s, dtype=float)
    sr, cr = np.sin(e[..., 0]), np.cos(e[..., 0])
    tp, cp = np.tan(e[..., 1]), np.cos(e[..., 1])
    p, q, r = w[..., 0], w[..., 1], w[..., 2]
    return np.stack(
        [p + sr * tp * q + cr * tp * r, cr * q - sr * r, (sr * q + cr * r) / cp], axis=-1
    )


def body_rates_from_euler_rates(euler_rad: ArrayLike, euler_rates_rad_s: ArrayLike) -> F64:
    """Body rates (p, q, r) from Z-Y-X Euler-angle rates: the inverse of W."""
    e = np.asarray(euler_rad, dtype=float)
    d = np.asarray(euler_rates_rad_s, dtype=float)
    sr, cr = np.sin(e[..., 0]), np.cos(e[..., 0])
    sp, cp = np.sin(e[..., 1]), np.cos(e[..., 1])
    dr, dp, dy = d[..., 0], d[..., 1], d[..., 2]
    return np.stack([dr - sp * dy, cr * dp + sr * cp * dy, -sr * dp + cr * cp * dy], axis=-1)


# --- local frames on the earth ---------------------------------------------------------------


def ne_offset_m(lat0_deg: float, lon0_deg: float, lat_deg: float, lon_deg: float) -> F64:
    """North and east (m) of (lat, lon) from the origin (lat0, lon0): an equirectangular
    projection with PX4's earth radius (exact to far below a millimetre over metres)."""
    north = math.radians(lat_deg - lat0_deg) * EARTH_RADIUS_M
    east = math.radians(lon_deg - lon0_deg) * EARTH_RADIUS_M * math.cos(math.radians(lat0_deg))
    return np.array([north, east])


def latlon_from_ne_s(
    lat0_deg: float, lon0_deg: float, north_m: float, east_m: float
) -> tuple[float, float]:
    """(lat, lon) in degrees of the point north/east (m) of the origin: :func:`ne_offset_m`
    inverted."""
    lat = lat0_deg + math.degrees(north_m / EARTH_RADIUS_M)
    lon = lon0_deg + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(lat0_deg))))
    return lat, lon
