"""The structural-synthesis attitude controller (thesis 3.2.2, docs/control-law.md section 4).

For each Euler angle with error ``E = eta - eta_ref`` (yaw wrapped), ``S = E' + k E`` and
``S' = -alpha S`` give

    eta''_cmd = eta''_ref - (k + alpha)(eta' - eta'_ref) - k alpha E
    u_x = I_xx phi''   + (I_zz - I_yy) theta' psi'
    u_y = I_yy theta'' + (I_xx - I_zz) phi' psi'
    u_z = I_zz psi''

(the same form holds in FRD/NED as in the thesis's FLU/NWU). Euler rates come from body rates
through W. The reference derivatives are zero (``"zero"``, the PD form), first-order filtered
numerical derivatives (``"filtered"``, time constant ``ref_filter_tau_s``), or given by the
caller (``"analytic"``: :mod:`quadtune.core.refderiv`, from the position law). Trim offsets
(N m, FRD) are added to the torques. The law has no integral term, so a constant disturbance
torque d leaves a static error ``E = d / (I k alpha)`` (thesis 4.2.2).
"""

from __future__ import annotations

import math

from quadtune.core.frames import wrap_pi_s
from quadtune.core.lawparams import AttitudeGains
from quadtune.core.params import Controller, Gains, Trim, Vehicle

Vec3 = tuple[float, float, float]


class AttitudeController:
    """AttitudeController of the thesis: update(angles, rates) -> get_u_values()."""

    def __init__(self, vehicle: Vehicle, gains: Gains, controller: Controller, trim: Trim) -> None:
        self.inertia = vehicle.inertia_kg_m2
        self.trim_frd_nm = trim.torque_frd_nm
        self.set_algorithm_params(gains, controller)
        self._euler: Vec3 = (0.0, 0.0, 0.0)
        self._omega: Vec3 = (0.0, 0.0, 0.0)
        self._ref: Vec3 = (0.0, 0.0, 0.0)
        self._ref_prev: Vec3 | None = None
        self._ref_d: Vec3 = (0.0, 0.0, 0.0)
        self._ref_dd: Vec3 = (0.0, 0.0, 0.0)
        self._u: Vec3 | None = None
        self.last_error_rad: Vec3 = (0.0, 0.0, 0.0)

    def set_algorithm_params(self, gains: Gains, controller: Controller) -> None:
        """Change the gains and the reference-derivative option."""
        self.k = (gains.k_roll, gains.k_pitch, gains.k_yaw)
        self.alpha = (gains.alpha_roll, gains.alpha_pitch, gains.alpha_yaw)
        self.filtered = controller.ref_derivatives == "filtered"
        self.tau_s = controller.ref_filter_tau_s
        self._u = None

    def set_reference(
        self,
        euler_ref_rad: Vec3,
        dt_s: float = 0.0,
        derivatives: tuple[float, float, float, float, float, float] | None = None,
    ) -> None:
        """New reference angles; with the filtered option, dt_s drives the derivative filter.
        ``derivatives`` (rad/s, rad/s^2: three first, then three second) replace the filter's."""
        if derivatives is not None:
            self._ref_d = (derivatives[0], derivatives[1], derivatives[2])
            self._ref_dd = (derivatives[3], derivatives[4], derivatives[5])
        elif self.filtered and dt_s > 0.0:
            self._filter_derivatives(euler_ref_rad, dt_s)
        self._ref = euler_ref_rad
        self._u = None

    def update(self, euler_rad: Vec3, omega_frd_rad_s: Vec3) -> None:
        """New attitude (Z-Y-X Euler, rad) and body rates (FRD, rad/s)."""
        self._euler = euler_rad
        self._omega = omega_frd_rad_s
        self._u = None

    def get_u_values(self) -> Vec3:
        """Body torques (N m, FRD), trim included."""
        if self._u is None:
            self._u = self._compute()
        return self._u

    def _filter_derivatives(self, ref: Vec3, dt: float) -> None:
        prev = self._ref_prev
        self._ref_prev = ref
        if prev is None:
            return
        a = dt / (self.tau_s + dt)
        d, dd = filter_ref_derivatives(ref, prev, self._ref_d, self._ref_dd, a, dt)
        self._ref_d, self._ref_dd = d, dd

    def gains(self) -> AttitudeGains:
        """The law's gains per axis."""
        (k_roll, k_pitch, k_yaw), (a_roll, a_pitch, a_yaw) = self.k, self.alpha
        return AttitudeGains(
            k_roll=k_roll,
            k_pitch=k_pitch,
            k_yaw=k_yaw,
            alpha_roll=a_roll,
            alpha_pitch=a_pitch,
            alpha_yaw=a_yaw,
        )

    def _compute(self) -> Vec3:
        ux, uy, uz, e_roll, e_pitch, e_yaw = attitude_torque(
            self._euler,
            self._omega,
            self._ref,
            self._ref_d,
            self._ref_dd,
            self.gains(),
            self.inertia,
            self.trim_frd_nm,
        )
        self.last_error_rad = (e_roll, e_pitch, e_yaw)
        return ux, uy, uz


def filter_ref_derivatives(
    ref: Vec3, prev: Vec3, d: Vec3, dd: Vec3, a: float, dt: float
) -> tuple[Vec3, Vec3]:
    """One step of the first-order filters on the reference's first and second derivatives.

    ``a = dt / (tau + dt)``; angles in rad, dt in s (yaw difference wrapped). Plain float code.
    """
    raw0, raw1, raw2 = ref[0] - prev[0], ref[1] - prev[1], wrap_pi_s(ref[2] - prev[2])
    d0 = d[0] + a * (raw0 / dt - d[0])
    d1 = d[1] + a * (raw1 / dt - d[1])
    d2 = d[2] + a * (raw2 / dt - d[2])
    dd0 = dd[0] + a * ((d0 - d[0]) / dt - dd[0])
    dd1 = dd[1] + a * ((d1 - d[1]) / dt - dd[1])
    dd2 = dd[2] + a * ((d2 - d[2]) / dt - dd[2])
    return (d0, d1, d2), (dd0, dd1, dd2)


def attitude_torque(
    euler: Vec3,
    omega: Vec3,
    ref: Vec3,
    ref_d: Vec3,
    ref_dd: Vec3,
    gains: AttitudeGains,
    inertia: Vec3,
    trim: Vec3,
) -> tuple[float, float, float, float, float, float]:
    """Body torques (N m, FRD, trim included) and the errors (rad) of the attitude law.

    ``euler``: Z-Y-X angles (rad); ``omega``: body rates (FRD, rad/s); the reference angles and
    their first and second derivatives; inertia (kg m^2). Plain float code.
    """
    roll, pitch, yaw = euler
    p, q, r = omega
    sr, cr = math.sin(roll), math.cos(roll)
    tp = math.tan(pitch)
    # Euler rates from body rates: (roll', pitch', yaw') = W (p, q, r)
    d_roll = p + sr * tp * q + cr * tp * r
    d_pitch = cr * q - sr * r
    d_yaw = (sr * q + cr * r) / math.cos(pitch)
    e_roll = roll - ref[0]
    e_pitch = pitch - ref[1]
    e_yaw = wrap_pi_s(yaw - ref[2])
    k0, k1, k2 = gains.k_roll, gains.k_pitch, gains.k_yaw
    a0, a1, a2 = gains.alpha_roll, gains.alpha_pitch, gains.alpha_yaw
    acc_roll = ref_dd[0] - (k0 + a0) * (d_roll - ref_d[0]) - k0 * a0 * e_roll
    acc_pitch = ref_dd[1] - (k1 + a1) * (d_pitch - ref_d[1]) - k1 * a1 * e_pitch
    acc_yaw = ref_dd[2] - (k2 + a2) * (d_yaw - ref_d[2]) - k2 * a2 * e_yaw
    ixx, iyy, izz = inertia
    return (
        ixx * acc_roll + (izz - iyy) * d_pitch * d_yaw + trim[0],
        iyy * acc_pitch + (ixx - izz) * d_roll * d_yaw + trim[1],
        izz * acc_yaw + trim[2],
        e_roll,
        e_pitch,
        e_yaw,
    )
