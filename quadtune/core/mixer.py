"""Quad-X motor mixing with PX4's numbering and signs (docs/control-law.md section 6).

Rotors in FRD, at ``(x_i, y_i) = (+-a, +-a)`` with ``a = l / sqrt(2)``:

    1 front-right CCW, 2 rear-left CCW, 3 front-left CW, 4 rear-right CW

Rotor ``i`` with thrust ``F_i`` (N) gives ``tau_x = -y_i F_i``, ``tau_y = x_i F_i``,
``tau_z = km_i F_i`` (``km_i = +lambda`` for CCW, ``-lambda`` for CW, as PX4's CA_ROTORn_KM) and
``T = sum F_i``. :meth:`Mixer.mix` inverts this and saturates with PX4's priority: thrust and
roll/pitch first (roll/pitch scaled down only if they cannot fit at any thrust), yaw last.

Normalised setpoints, as PX4 logs them (``vehicle_torque_setpoint``, ``vehicle_thrust_setpoint``):
a torque over :attr:`Mixer.torque_scale_frd_nm`, the N m that a setpoint of 1 produces under
PX4's pseudo-inverse allocation with its roll/pitch/yaw normalisation
(``ControlAllocationPseudoInverse::updateControlAllocationMatrixScale``): for a quad X that is
``2 l F_max`` in roll and pitch and ``4 lambda F_max`` in yaw; and a thrust over ``4 F_max``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from quadtune.core.params import Vec3, Vehicle

F64 = NDArray[np.float64]
ROTOR_SIGNS_XY = ((1.0, 1.0), (-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0))  # PX4 quad-X, FRD
ROTOR_CCW = (True, True, False, False)
Row4 = tuple[float, float, float, float]
Cols = tuple[Row4, Row4, Row4, Row4]  # rows of B^-1


def com_torque_frd_nm(com_offset_frd_m: Sequence[float] | F64, thrust_n: float) -> Vec3:
    """Torque (N m, FRD) of a thrust T along -z at a CoM offset r (m): (r_y T, -r_x T, 0).

    Plain float code, so the simulator's numba kernels compile this same function.
    """
    return (com_offset_frd_m[1] * thrust_n, -com_offset_frd_m[0] * thrust_n, 0.0)


def rotor_positions_frd_m(vehicle: Vehicle) -> F64:
    """(4, 2) rotor positions (x forward, y right) in m, PX4 order."""
    a = vehicle.arm_length_m / math.sqrt(2.0)
    return np.array(ROTOR_SIGNS_XY) * a


def effectiveness(vehicle: Vehicle) -> F64:
    """(4, 4) matrix B with [tau_x, tau_y, tau_z, T] = B @ F (N m, N)."""
    pos = rotor_positions_frd_m(vehicle)
    km = np.array([vehicle.moment_coeff_m if ccw else -vehicle.moment_coeff_m for ccw in ROTOR_CCW])
    return np.vstack([-pos[:, 1], pos[:, 0], km, np.ones(4)])


def px4_torque_scale(b_actuator: F64) -> F64:
    """N m per unit normalised torque setpoint, as PX4's allocator defines it.

    ``b_actuator`` maps actuator commands (0..1) to [tau_x, tau_y, tau_z, T]. PX4 divides each
    column of the pseudo-inverse by a scale: roll and pitch share
    ``max_j sqrt(|col_j|^2 / (n_j / 2))`` (n_j the non-zero entries), yaw uses the column's
    maximum; since B @ pinv(B) = I, a unit setpoint then produces 1 / scale N m.
    """
    mix = np.linalg.pinv(b_actuator)
    rp = []
    for j in (0, 1):
        n = int(np.count_nonzero(np.abs(mix[:, j]) > 1e-9))
        rp.append(math.sqrt(float(mix[:, j] @ mix[:, j]) / (n / 2.0)) if n else 1.0)
    yaw = float(mix[:, 2].max())
    scale = np.array([max(rp), max(rp), yaw if yaw > 0 else 1.0])
    return 1.0 / scale


class Mixer:
    """Torque and thrust to four motor thrusts, with prioritised saturation."""

    def __init__(self, vehicle: Vehicle) -> None:
        self.B = effectiveness(vehicle)
        self.B_inv = np.linalg.inv(self.B)
        self.f_max_n = vehicle.motor_max_thrust_n
        self.max_thrust_n = 4.0 * vehicle.motor_max_thrust_n
        self.torque_scale_frd_nm = px4_torque_scale(self.B * self.f_max_n)
        rows = [tuple(float(v) for v in self.B_inv[i]) for i in range(4)]
        self.cols: Cols = (rows[0], rows[1], rows[2], rows[3])  # type: ignore[assignment]

    def mix(
        self, tx: float, ty: float, tz: float, thrust_n: float
    ) -> tuple[tuple[float, float, float, float], bool]:
        """Motor thrusts (N, PX4 order) within [0, F_max], and whether anything saturated."""
        m0, m1, m2, m3, saturated = mix_s(tx, ty, tz, thrust_n, self.cols, self.f_max_n)
        return (m0, m1, m2, m3), saturated

    def wrench(self, motor_thrust_n: F64) -> F64:
        """[tau_x, tau_y, tau_z, T] (N m, N) of motor thrusts."""
        return self.B @ np.asarray(motor_thrust_n, dtype=float)

    def normalise_torque(self, torque_frd_nm: F64) -> F64:
        """Torque over the per-axis maximum, as PX4's vehicle_torque_setpoint."""
        return np.asarray(torque_frd_nm, dtype=float) / self.torque_scale_frd_nm


def mix_s(
    tx: float, ty: float, tz: float, thrust_n: float, cols: Cols, fmax: float
) -> tuple[float, float, float, float, bool]:
    """:meth:`Mixer.mix` as plain float code (the simulator compiles it): B^-1 rows ``cols``,
    motor limit ``fmax`` (N); returns the four thrusts (N) and whether anything saturated."""
    c0, c1, c2, c3 = cols
    m0 = c0[0] * tx + c0[1] * ty + c0[2] * tz + c0[3] * thrust_n
    m1 = c1[0] * tx + c1[1] * ty + c1[2] * tz + c1[3] * thrust_n
    m2 = c2[0] * tx + c2[1] * ty + c2[2] * tz + c2[3] * thrust_n
    m3 = c3[0] * tx + c3[1] * ty + c3[2] * tz + c3[3] * thrust_n
    if min(m0, m1, m2, m3) >= 0.0 and max(m0, m1, m2, m3) <= fmax:
        return m0, m1, m2, m3, False  # the common case: nothing to saturate
    return _mix_saturated(tx, ty, tz, thrust_n, cols, fmax)


def _mix_saturated(
    tx: float, ty: float, tz: float, thrust_n: float, cols: Cols, fmax: float
) -> tuple[float, float, float, float, bool]:
    c0, c1, c2, c3 = cols
    r0, r1 = c0[0] * tx + c0[1] * ty, c1[0] * tx + c1[1] * ty
    r2, r3 = c2[0] * tx + c2[1] * ty, c3[0] * tx + c3[1] * ty
    y0, y1, y2, y3 = c0[2] * tz, c1[2] * tz, c2[2] * tz, c3[2] * tz
    saturated = False
    # 1. roll/pitch must fit in [0, fmax]: scale it down only if its spread is too wide
    spread = max(r0, r1, r2, r3) - min(r0, r1, r2, r3)
    if spread > fmax:
        k = fmax / spread
        r0, r1, r2, r3 = r0 * k, r1 * k, r2 * k, r3 * k
        saturated = True
    m0, m1 = c0[3] * thrust_n + r0, c1[3] * thrust_n + r1
    m2, m3 = c2[3] * thrust_n + r2, c3[3] * thrust_n + r3
    # 2. shift the collective thrust so that thrust and roll/pitch fit
    lo, hi = min(m0, m1, m2, m3), max(m0, m1, m2, m3)
    if lo < 0.0:
        m0, m1, m2, m3 = m0 - lo, m1 - lo, m2 - lo, m3 - lo
        saturated = True
    elif hi > fmax:
        over = hi - fmax
        m0, m1, m2, m3 = m0 - over, m1 - over, m2 - over, m3 - over
        saturated = True
    # 3. yaw last: the largest fraction of it that keeps every motor in range
    k = _yaw_fraction(1.0, m0, y0, fmax)
    k = _yaw_fraction(k, m1, y1, fmax)
    k = _yaw_fraction(k, m2, y2, fmax)
    k = _yaw_fraction(k, m3, y3, fmax)
    if k < 1.0:
        saturated = True
    return (
        min(fmax, max(0.0, m0 + k * y0)),
        min(fmax, max(0.0, m1 + k * y1)),
        min(fmax, max(0.0, m2 + k * y2)),
        min(fmax, max(0.0, m3 + k * y3)),
        saturated,
    )


def _yaw_fraction(k: float, m: float, yaw: float, fmax: float) -> float:
    if yaw > 0.0 and m + yaw > fmax:
        return min(k, max(0.0, (fmax - m) / yaw))
    if yaw < 0.0 and m + yaw < 0.0:
        return min(k, max(0.0, -m / yaw))
    return k
