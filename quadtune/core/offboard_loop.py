"""The path loop as ``fly`` flies it through PX4: margins and the estimate's floor (pure numpy).

Across the path, linearised on a straight line, the cross-track error ``x`` (m) obeys ``x'' =
G(s) a`` with ``a`` the law's acceleration command and ``G`` what PX4 makes of the tilt
setpoint:

    G(s) = e^{-s d} / (1 + T s) * (1 + lead s / (1 + t_f s))

(PX4's attitude loop: time constant ``T``, dead time ``d`` including the position estimate's
age; fly's tilt lead ``lead`` with its derivative low-pass ``t_f``). The law flies the state
predicted ``lag`` ahead (``F_p = x + lag v``) with the double pole ``k = alpha = p`` and the
integral ``ki_f``:

    a = -(K_x x_hat + K_v v_law),   K_x = p^2 + ki_f / s,   K_v = K_x lag + 2 p

where ``x_hat = x + w_p`` is the estimate and ``v_law = (1 - B) v_hat + B s x_hat`` the
velocity the law flies, ``B = 1 / (1 + tau_b s)`` fly's complementary blend (``B = 0``
without one) and ``v_hat = x' + w_v`` the estimator's velocity. With ``D = s^2 + G (K_x + K_v
s)`` the estimate's cross-track error is

    x_hat = [s^2 + G K_v s (1 - B)] / D * w_p  -  G K_v (1 - B) / D * w_v.

:func:`open_loop` is the loop ``G (K_x + K_v s) / s^2``; :func:`closed_loop_poles` its closed
loop's roots (the dead time as a Pade approximant); :func:`margins` its phase margin and the
frequency it would ring at; :func:`estimate_floor_m` the RMS of ``x_hat`` and
:func:`truth_floor_m` that of the true ``x = x_hat - w_p`` (in the estimator's frame) when
``w_p`` and ``w_v`` are independent first-order Gauss-Markov processes (standard deviation
``sigma``, correlation time ``tau``: two-sided density ``2 sigma^2 tau / (1 + (w tau)^2)``): the
error an estimator like PX4's EKF2 on SIH leaves however good the law is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]
C128 = NDArray[np.complex128]

#: Frequencies the loop is evaluated on (rad/s): 0.001 to 1000 rad/s, log-spaced.
OMEGA_RAD_S: F64 = np.logspace(-3, 3, 6001)


@dataclass(frozen=True)
class InnerLoop:
    """PX4's tilt response to fly's setpoint: first-order ``time_constant_s`` and
    ``dead_time_s`` (s; the dead time includes the position estimate's age)."""

    time_constant_s: float
    dead_time_s: float


@dataclass(frozen=True)
class Compensation:
    """What fly adds (``offboard``'s keys of the same names; seconds, ``ki_f`` 1/s^3)."""

    lead_s: float = 0.0
    lead_filter_s: float = 0.05
    lag_s: float = 0.0
    ki_f: float = 0.0
    velocity_blend_s: float = 0.0


@dataclass(frozen=True)
class EstimatorError:
    """One horizontal axis of an estimator's error: Gauss-Markov position and velocity errors
    (m, m/s; correlation times s), independent of each other."""

    pos_std_m: float
    pos_tau_s: float
    vel_std_m_s: float
    vel_tau_s: float


@dataclass(frozen=True)
class Margins:
    """The loop's phase margin (deg; -inf: unstable), its crossover and the frequency where
    the sensitivity peaks (Hz), and that peak ``max |1 / (1 + L)|``."""

    stable: bool
    phase_margin_deg: float
    crossover_hz: float
    peak_sensitivity: float
    peak_hz: float


def _s(omega: F64) -> C128:
    return np.asarray(1j * omega, dtype=np.complex128)


def plant(inner: InnerLoop, comp: Compensation, omega: F64 = OMEGA_RAD_S) -> C128:
    """``G(j omega)``: PX4's attitude loop with fly's tilt lead."""
    s = _s(omega)
    g = np.exp(-s * inner.dead_time_s) / (1.0 + inner.time_constant_s * s)
    if comp.lead_s > 0.0:
        g = g * (1.0 + comp.lead_s * s / (1.0 + comp.lead_filter_s * s))
    return np.asarray(g)


def _gains(p: float, comp: Compensation, s: C128) -> tuple[C128, C128]:
    k_x = p * p + comp.ki_f / s
    return np.asarray(k_x), np.asarray(k_x * comp.lag_s + 2.0 * p)


def open_loop(p: float, inner: InnerLoop, comp: Compensation, omega: F64 = OMEGA_RAD_S) -> C128:
    """``L(j omega) = G (K_x + K_v s) / s^2`` for the double pole ``p`` (1/s)."""
    s = _s(omega)
    k_x, k_v = _gains(p, comp, s)
    return np.asarray(plant(inner, comp, omega) * (k_x + k_v * s) / (s * s))


#: e^{-s d} as its (3, 3) Pade approximant, for the closed loop's roots (coefficients of
#: (s d)^0..3 in numerator and denominator).
PADE_NUM = (1.0, -1.0 / 2.0, 1.0 / 10.0, -1.0 / 120.0)
PADE_DEN = (1.0, 1.0 / 2.0, 1.0 / 10.0, 1.0 / 120.0)


def _poly(coeffs_low_first: tuple[float, ...] | list[float]) -> np.poly1d:
    return np.poly1d(list(coeffs_low_first)[::-1])


def closed_loop_poles(p: float, inner: InnerLoop, comp: Compensation) -> C128:
    """Roots (1/s) of ``s^3 (1 + T s) [(1 + t_f s)] Q + P [1 + (lead + t_f) s] N`` where
    ``N = (p^2 lag + 2 p) s^2 + (p^2 + ki_f lag) s + ki_f`` is the law's numerator and ``P / Q``
    the dead time's Pade approximant."""
    d = inner.dead_time_s
    pade_p = _poly([c * d**i for i, c in enumerate(PADE_NUM)])
    pade_q = _poly([c * d**i for i, c in enumerate(PADE_DEN)])
    law = _poly([comp.ki_f, p * p + comp.ki_f * comp.lag_s, p * p * comp.lag_s + 2.0 * p])
    den = _poly([0.0, 0.0, 0.0, 1.0]) * _poly([1.0, inner.time_constant_s]) * pade_q
    num = pade_p * law
    if comp.lead_s > 0.0:
        den = den * _poly([1.0, comp.lead_filter_s])
        num = num * _poly([1.0, comp.lead_s + comp.lead_filter_s])
    coeffs = (den + num).coeffs
    if comp.ki_f == 0.0:  # no integral: the s of ``s^3`` and of ``N`` cancel
        coeffs = coeffs[:-1]
    return np.asarray(np.roots(coeffs), dtype=np.complex128)


def _stable(p: float, inner: InnerLoop, comp: Compensation) -> bool:
    return bool(np.all(closed_loop_poles(p, inner, comp).real < 0.0))


def margins(p: float, inner: InnerLoop, comp: Compensation) -> Margins:
    """Phase margin at the last gain crossover, sensitivity peak, and stability."""
    lw = open_loop(p, inner, comp)
    mag = np.abs(lw)
    cross = np.flatnonzero((mag[:-1] >= 1.0) & (mag[1:] < 1.0))
    stable = _stable(p, inner, comp)
    sens = np.abs(1.0 / (1.0 + lw))
    i_pk = int(np.argmax(sens))
    if len(cross) == 0:
        return Margins(stable, math.inf, 0.0, float(sens[i_pk]), OMEGA_RAD_S[i_pk] / (2 * math.pi))
    i = int(cross[-1])
    pm = math.degrees(math.pi + float(np.angle(lw[i])))
    pm = (pm + 180.0) % 360.0 - 180.0
    return Margins(
        stable,
        pm if stable else -math.inf,
        float(OMEGA_RAD_S[i] / (2 * math.pi)),
        float(sens[i_pk]) if stable else math.inf,
        float(OMEGA_RAD_S[i_pk] / (2 * math.pi)),
    )


def fastest_pole(
    inner: InnerLoop, comp: Compensation, phase_margin_deg: float, p_max: float
) -> float:
    """The largest double pole ``p <= p_max`` (1/s) whose loop is stable with at least
    ``phase_margin_deg``: a scan from ``p_max`` down in 1 % steps (0 when none is)."""
    p = p_max
    while p > 0.05:
        m = margins(p, inner, comp)
        if m.stable and m.phase_margin_deg >= phase_margin_deg:
            return p
        p *= 0.99
    return 0.0


def _gm_density(std: float, tau: float, omega: F64) -> F64:
    return np.asarray(2.0 * std * std * tau / (1.0 + (omega * tau) ** 2))


def _floor_m(
    p: float, inner: InnerLoop, comp: Compensation, err: EstimatorError, truth: bool
) -> float:
    if not _stable(p, inner, comp):
        return math.inf
    om = OMEGA_RAD_S
    s = _s(om)
    g = plant(inner, comp, om)
    k_x, k_v = _gains(p, comp, s)
    b = 1.0 / (1.0 + comp.velocity_blend_s * s) if comp.velocity_blend_s > 0 else 0.0 * s
    d = s * s + g * (k_x + k_v * s)
    est_p = (s * s + g * k_v * s * (1.0 - b)) / d
    h_p = est_p - 1.0 if truth else est_p  # x = x_hat - w_p
    h_v = g * k_v * (1.0 - b) / d
    dens = np.abs(h_p) ** 2 * _gm_density(err.pos_std_m, err.pos_tau_s, om) + np.abs(
        h_v
    ) ** 2 * _gm_density(err.vel_std_m_s, err.vel_tau_s, om)
    # two-sided: twice the integral over omega > 0, divided by 2 pi
    return math.sqrt(float(np.trapezoid(dens, om)) / math.pi)


def estimate_floor_m(p: float, inner: InnerLoop, comp: Compensation, err: EstimatorError) -> float:
    """RMS (m) of the estimate's cross-track error ``x_hat`` from the estimator's own error
    (module docstring); inf when the loop is unstable."""
    return _floor_m(p, inner, comp, err, truth=False)


def truth_floor_m(p: float, inner: InnerLoop, comp: Compensation, err: EstimatorError) -> float:
    """RMS (m) of the true cross-track error ``x = x_hat - w_p`` from the same errors, in the
    estimator's own frame; inf when the loop is unstable."""
    return _floor_m(p, inner, comp, err, truth=True)
