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
        self._cols = [tuple(float(v) for v in self.B_inv[i]) for i in range(4)]

    def mix(
        self, tx: float, ty: float, tz: float, thrust_n: float
    ) -> tuple[tuple[float, float, float, float], bool]:
        """Motor thrusts (N, PX4 order) within [0, F_max], and whether anything saturated."""
        fmax = self.f_max_n
        c0, c1, c2, c3 = self._cols
        m0 = c0[0] * tx + c0[1] * ty + c0[2] * tz + c0[3] * thrust_n
        m1 = c1[0] * tx + c1[1] * ty + c1[2] * tz + c1[3] * thrust_n
        m2 = c2[0] * tx + c2[1] * ty + c2[2] * tz + c2[3] * thrust_n
        m3 = c3[0] * tx + c3[1] * ty + c3[2] * tz + c3[3] * thrust_n
        if min(m0, m1, m2, m3) >= 0.0 and max(m0, m1, m2, m3) <= fmax:
            return (m0, m1, m2, m3), False  # the common case: nothing to saturate
        return self._mix_saturated(tx, ty, tz, thrust_n)

    def _mix_saturated(
        self, tx: float, ty: float, tz: float, thrust_n: float
    ) -> tuple[tuple[float, float, float, float], bool]:
        fmax = self.f_max_n
        c = self._cols
        rp = [c[i][0] * tx + c[i][1] * ty for i in range(4)]
        base = [c[i][3] * thrust_n for i in range(4)]
        yaw = [c[i][2] * tz for i in range(4)]
        saturated = False
        # 1. roll/pitch must fit in [0, fmax]: scale it down only if its spread is too wide
        spread = max(rp) - min(rp)
        if spread > fmax:
            k = fmax / spread
            rp = [v * k for v in rp]
            saturated = True
        m = [base[i] + rp[i] for i in range(4)]
        # 2. shift the collective thrust so that thrust and roll/pitch fit
        lo, hi = min(m), max(m)
        if lo < 0.0:
            m = [v - lo for v in m]
            saturated = True
        elif hi > fmax:
            m = [v - (hi - fmax) for v in m]
            saturated = True
        # 3. yaw last: the largest fraction of it that keeps every motor in range
        k = 1.0
        for i in range(4):
            if yaw[i] > 0.0 and m[i] + yaw[i] > fmax:
                k = min(k, max(0.0, (fmax - m[i]) / yaw[i]))
            elif yaw[i] < 0.0 and m[i] + yaw[i] < 0.0:
                k = min(k, max(0.0, -m[i] / yaw[i]))
        if k < 1.0:
            saturated = True
        out = [min(fmax, max(0.0, m[i] + k * yaw[i])) for i in range(4)]
        return (out[0], out[1], out[2], out[3]), saturated

    def wrench(self, motor_thrust_n: F64) -> F64:
        """[tau_x, tau_y, tau_z, T] (N m, N) of motor thrusts."""
        return self.B @ np.asarray(motor_thrust_n, dtype=float)

    def normalise_torque(self, torque_frd_nm: F64) -> F64:
        """Torque over the per-axis maximum, as PX4's vehicle_torque_setpoint."""
        return np.asarray(torque_frd_nm, dtype=float) / self.torque_scale_frd_nm
