"""Preflight trim estimators on arrays: torque offsets and hover thrust.

The equations are in docs/control-law.md section 7.

An imperfect centre of mass adds a constant body torque ``d`` (FRD, N*m). The thesis cancels it
with a constant offset ``delta = -d`` added to the torque commands. From a steady hover:

- **A, under the structural law** (docs/control-law.md section 4, no integral term): the hover
  settles where ``0 = u + d`` with ``u = -I k alpha E``, ``E = eta - eta_ref`` (actual minus
  reference, yaw wrapped). So ``delta_hat = -I_i k_i alpha_i * mean(E_i)`` per axis, plus two
  finite-window terms that vanish in a perfectly steady hover (:func:`window_terms_frd_nm`). That
  is the correction on top of the trim the flight already had: the trim to apply is
  ``trim_flown + delta_hat``.
- **B, under an integrating controller** (stock PX4): the commanded torque settles at ``-d``, so
  ``delta_hat = mean(torque setpoint)``. PX4 logs it normalised; :func:`torque_scale_frd_nm` (the
  PX4 allocator's scale) gives the N*m that a setpoint of 1 stands for.
- **Hover thrust**, as PX4's ``MPC_THR_HOVER``: the normalised thrust whose *vertical* part holds
  the weight, ``mean(-T_z * R33)``, where ``T_z`` is the body-z thrust setpoint (negative up) and
  ``R33 = cos(roll) cos(pitch)`` the tilt factor. PX4's position controller commands
  ``thrust_z_ned = -MPC_THR_HOVER`` at zero acceleration and divides by the same tilt factor to get
  the collective (body) thrust, so this inverts exactly what PX4 does.

Every mean comes with a 95 % confidence interval from :func:`quadtune.estimate.stats.mean_ci`, which
accounts for the autocorrelation of the samples. numpy and scipy, no IO; raises, never prints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadtune.core.errors import LogError
from quadtune.core.frames import attitude_error_rad as frames_attitude_error_rad
from quadtune.core.frames import dcm_from_quat, euler_from_quat
from quadtune.core.mixer import Mixer
from quadtune.core.params import Gains, Vehicle
from quadtune.estimate.stats import MIN_SAMPLES, MeanCI, mean_ci_columns

F64 = NDArray[np.float64]

__all__ = [
    "MIN_SAMPLES",
    "MeanCI",
    "TorqueEstimate",
    "attitude_error_rad",
    "estimate_structural",
    "estimate_setpoint",
    "estimate_hover_thrust",
    "hold",
    "torque_scale_frd_nm",
    "mean_ci_columns",
    "structural_gain",
    "tilt_factor",
    "window_terms_frd_nm",
    "mean_rate",
]

#: Method A's window terms average the signals over this long at each end of the window [s].
END_SPAN_S = 0.2


@dataclass(frozen=True)
class TorqueEstimate:
    """The torque offset to apply, FRD, N*m, with the pieces it was built from.

    ``offset_frd_nm`` is the total trim to set (method A: ``trim_flown_frd_nm`` + correction);
    ``correction_frd_nm`` is what the log shows on top of the trim flown; ``offset_norm`` is the
    normalised mean torque setpoint (method B only, as logged).
    """

    method: str
    offset_frd_nm: MeanCI[F64]
    correction_frd_nm: MeanCI[F64]
    trim_flown_frd_nm: F64
    offset_norm: MeanCI[F64] | None
    torque_scale_frd_nm: F64 | None


# --- signal preparation ---------------------------------------------------------------------------


def hold(t_src_s: ArrayLike, values: ArrayLike, t_dst_s: ArrayLike) -> F64:
    """Zero-order hold of ``values`` (sampled at ``t_src_s``, increasing) at times ``t_dst_s``.

    A setpoint holds until the next one is published, so this is how PX4 itself sees it. Times
    before the first source sample give NaN.
    """
    t_src = np.asarray(t_src_s, dtype=float)
    v = np.asarray(values, dtype=float)
    t_dst = np.asarray(t_dst_s, dtype=float)
    idx = np.searchsorted(t_src, t_dst, side="right") - 1
    out = v[np.clip(idx, 0, None)].copy()
    out[idx < 0] = np.nan
    return out


def attitude_error_rad(q_att: ArrayLike, q_sp: ArrayLike) -> F64:
    """``E = eta - eta_ref`` (N, 3) from quaternions (:func:`.frames.attitude_error_rad`)."""
    return frames_attitude_error_rad(euler_from_quat(q_att), euler_from_quat(q_sp))


def tilt_factor(q_att: ArrayLike) -> F64:
    """``R33 = cos(roll) cos(pitch)``: the vertical part of a unit body-z thrust."""
    return dcm_from_quat(q_att)[..., 2, 2]


# --- the mixer's torque scale --------------------------------------------------------------------


def torque_scale_frd_nm(vehicle: Vehicle) -> F64:
    """N*m per unit normalised torque setpoint, per FRD axis, as PX4's allocator defines it.

    This is :attr:`quadtune.core.mixer.Mixer.torque_scale_frd_nm` (``2 l T_max`` in roll and
    pitch, ``4 lambda T_max`` in yaw for the quad X), the same scale the simulator logs its
    torque setpoints with.
    """
    return np.asarray(Mixer(vehicle).torque_scale_frd_nm, dtype=float).copy()


# --- estimators -----------------------------------------------------------------------------------


def structural_gain(vehicle: Vehicle, gains: Gains) -> F64:
    """``I_i k_i alpha_i`` per axis (N*m per rad): the law's static stiffness.

    docs/control-law.md section 4.
    """
    inertia = np.asarray(vehicle.inertia_kg_m2, dtype=float)
    k = np.array([gains.k_roll, gains.k_pitch, gains.k_yaw])
    alpha = np.array([gains.alpha_roll, gains.alpha_pitch, gains.alpha_yaw])
    return inertia * k * alpha


def mean_rate(
    t_s: ArrayLike, values: ArrayLike, end_span_s: float = 0.0, *, angles: bool = False
) -> F64:
    """Mean derivative of ``values`` (N, k) over its time span, from the change of the signal.

    ``(mean over the last end_span_s - mean over the first end_span_s) / (difference of the
    mean times of those samples)``; with ``end_span_s = 0`` that is ``(v[-1] - v[0]) / T``
    exactly. Averaging the ends over a few samples keeps sensor noise out of the result.
    ``angles``: unwrap along time first, so a yaw crossing +-pi counts as a small change.
    """
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(values, dtype=float)
    if angles:
        v = np.unwrap(v, axis=0)
    first = t <= t[0] + end_span_s
    last = t >= t[-1] - end_span_s
    span = float(t[last].mean() - t[first].mean())
    if not span > 0.0:
        raise LogError(f"expected a window longer than 2 x {end_span_s:g} s, got {span:g} s")
    return (v[last].mean(axis=0) - v[first].mean(axis=0)) / span


def window_terms_frd_nm(
    t_s: ArrayLike,
    euler_rad: ArrayLike,
    euler_ref_rad: ArrayLike,
    omega: tuple[ArrayLike, ArrayLike] | None,
    vehicle: Vehicle,
    gains: Gains,
    ref_derivatives: str = "zero",
    end_span_s: float = END_SPAN_S,
) -> F64:
    """The finite-window terms of method A (N*m, FRD), zero in a perfectly steady hover.

    Averaging ``I omega_dot = u + d`` over the window with the law's torque
    ``u = -I [k alpha E + (k + alpha)(eta_dot - eta_dot_ref)]`` (docs/control-law.md section 4; the
    gyroscopic and Euler-rate coupling terms vanish in hover) gives exactly

        -d = -I k alpha mean(E) - I (k + alpha) mean(eta_dot - eta_dot_ref) - I mean(omega_dot)

    and the mean of a derivative is the change of its signal over the window
    (:func:`mean_rate`, ends averaged over ``end_span_s``). This returns the last two terms.
    ``mean(eta_dot_ref)`` is 0 when the law takes the reference derivatives as zero
    (``controller.ref_derivatives: zero``). ``omega`` is ``(t_s, omega_frd_rad_s)`` over the
    window; without it (None) the last term is left out. A slowly decaying sway in the window
    biases ``mean(E)`` by up to about 1 %; these terms remove that.
    """
    inertia = np.asarray(vehicle.inertia_kg_m2, dtype=float)
    k = np.array([gains.k_roll, gains.k_pitch, gains.k_yaw])
    alpha = np.array([gains.alpha_roll, gains.alpha_pitch, gains.alpha_yaw])
    rate = mean_rate(t_s, euler_rad, end_span_s, angles=True)
    if ref_derivatives != "zero":
        rate = rate - mean_rate(t_s, euler_ref_rad, end_span_s, angles=True)
    terms = -inertia * (k + alpha) * rate
    if omega is not None:
        terms = terms - inertia * mean_rate(omega[0], omega[1], end_span_s)
    return terms


def estimate_structural(
    error_rad: ArrayLike,
    vehicle: Vehicle,
    gains: Gains,
    trim_flown_frd_nm: ArrayLike = (0.0, 0.0, 0.0),
    window_terms_nm: ArrayLike = (0.0, 0.0, 0.0),
) -> TorqueEstimate:
    """Method A: ``delta_hat = trim_flown - I k alpha mean(E) + window terms``.

    ``E`` (N, 3) are the attitude errors; ``window_terms_nm`` comes from
    :func:`window_terms_frd_nm` (zeros: the plain estimator of docs/control-law.md section 7).
    The CI is that of ``mean(E)``, scaled; the window terms are taken as exact.
    """
    e = np.asarray(error_rad, dtype=float)
    if e.ndim != 2 or e.shape[1] != 3:
        raise LogError(f"expected attitude errors of shape (N, 3), got {e.shape}")
    flown = np.asarray(trim_flown_frd_nm, dtype=float)
    correction = mean_ci_columns(e).scaled(-structural_gain(vehicle, gains))
    correction = correction.shifted(np.asarray(window_terms_nm, dtype=float))
    return TorqueEstimate("A", correction.shifted(flown), correction, flown, None, None)


def estimate_setpoint(torque_sp_norm: ArrayLike, torque_scale_nm: ArrayLike) -> TorqueEstimate:
    """Method B: ``delta_hat = mean(torque setpoint)``, normalised and times the mixer's scale."""
    sp = np.asarray(torque_sp_norm, dtype=float)
    if sp.ndim != 2 or sp.shape[1] != 3:
        raise LogError(f"expected torque setpoints of shape (N, 3), got {sp.shape}")
    scale = np.asarray(torque_scale_nm, dtype=float)
    norm = mean_ci_columns(sp)
    nm = norm.scaled(scale)
    return TorqueEstimate("B", nm, nm, np.zeros(3), norm, scale)


def estimate_hover_thrust(thrust_z_norm: ArrayLike, tilt: ArrayLike | None = None) -> MeanCI[F64]:
    """``MPC_THR_HOVER`` estimate: mean of ``-T_z * R33`` (tilt factor 1 when ``tilt`` is None)."""
    tz = np.asarray(thrust_z_norm, dtype=float).reshape(-1)
    r33 = np.ones_like(tz) if tilt is None else np.asarray(tilt, dtype=float).reshape(-1)
    if r33.shape != tz.shape:
        raise LogError(f"expected one tilt factor per thrust sample, got {r33.shape} {tz.shape}")
    return mean_ci_columns(-tz * r33)
