"""The attitude loop as a first-order lag plus dead time, fitted to setpoint and response.

Per axis, the response ``y`` to the attitude setpoint ``u`` is modelled as

    T x'(t) = u(t - d) - x(t),    y(t) = x(t) + b

(time constant ``T``, dead time ``d``, offset ``b``), sampled exactly on a uniform grid with the
setpoint held between samples (:func:`simulate_lag`). :func:`fit_lag` fits ``(T, d, b)`` by
``scipy.optimize.least_squares`` over one or more segments (each starts from its first
measured sample) and gives the low-frequency lag ``T + d``, the time a slow sinusoid is
delayed by: its phase lag ``atan(w T) + w d`` over ``w``, as :func:`model_time_lag_s` states.

The intervals are Gauss-Newton ones (``(J^T J)^-1 s^2``) widened by the residuals'
integrated autocorrelation time (:mod:`quadtune.estimate.stats`), since neighbouring residuals
of a smooth response are far from independent. :func:`sine_time_lag_s` measures the lag of a
commanded sinusoid directly, by least squares on ``sin``, ``cos`` and a constant.

numpy and scipy, no IO; raises :class:`~quadtune.core.errors.LogError`, never prints.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from quadtune.core.errors import LogError
from quadtune.estimate.stats import integrated_autocorr_time, t_quantile

F64 = NDArray[np.float64]

__all__ = [
    "LagFit",
    "fit_lag",
    "matching_delay_s",
    "model_time_lag_s",
    "simulate_lag",
    "sine_time_lag_s",
]

#: Bounds of the fit: time constant and dead time [s].
T_BOUNDS_S = (0.005, 2.0)
D_BOUNDS_S = (0.0, 0.5)
#: At least this many samples in all segments together.
MIN_FIT_SAMPLES = 200


@dataclass(frozen=True)
class LagFit:
    """A fitted first-order lag plus dead time; intervals are 95 %."""

    time_constant_s: float
    dead_time_s: float
    offset: float
    lag_s: float  # T + d
    lag_ci_s: tuple[float, float]
    time_constant_ci_s: tuple[float, float]
    dead_time_ci_s: tuple[float, float]
    n_samples: int
    n_eff: float
    r2: float  # 1 - SSE / (sum of squared deviations of the response from its segment means)
    rms_residual: float


def simulate_lag(u: F64, dt_s: float, time_constant_s: float, dead_time_s: float, x0: float) -> F64:
    """``x`` on the grid: ``T x' = u(t - d) - x`` stepped exactly from ``x0``.

    ``x[k+1] = a x[k] + (1 - a) u_d[k]`` with ``a = exp(-dt / T)``, where ``u_d[k]`` is the
    delayed input at the middle of the step, ``u((k + 1/2) dt - d)``, linearly interpolated
    (its first value before the start). Taking the middle, not the start, of each step keeps
    the half-sample delay of a zero-order hold out of the fitted dead time.
    """
    from scipy.signal import lfilter

    n = u.size
    k = np.arange(n, dtype=float)
    ud = np.interp(k + 0.5 - dead_time_s / dt_s, k, u)
    a = math.exp(-dt_s / time_constant_s)
    x = np.empty(n)
    x[0] = x0
    if n > 1:
        x[1:], _ = lfilter([1.0 - a], [1.0, -a], ud[:-1], zi=[a * x0])
    return x


@dataclass(frozen=True)
class _Joined:
    """Segments joined end to end, so that one filter pass simulates them all."""

    u: F64
    y: F64
    start: F64  # per sample: the index of its segment's first sample
    first: NDArray[np.int64]  # per segment: its first sample's index
    seg: NDArray[np.int64]  # per sample: its segment

    @classmethod
    def of(cls, segs: Sequence[tuple[F64, F64]]) -> _Joined:
        lengths = np.array([u.size for u, _ in segs])
        first = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
        seg = np.repeat(np.arange(len(segs)), lengths)
        u = np.concatenate([u for u, _ in segs])
        y = np.concatenate([y for _, y in segs])
        return cls(u, y, first[seg].astype(float), first, seg)


def _simulate_joined(j: _Joined, dt_s: float, t_c: float, d: float, x0: F64) -> F64:
    """:func:`simulate_lag` on every segment of ``j`` at once, segment ``i`` from ``x0[i]``.

    The delayed input is clamped to each segment's own start; one filter pass runs over the
    joined input, and each segment's response is then corrected by ``a^(k - k0) (x0 - x[k0])``
    (the recursion is linear, so that is exactly a fresh start at ``k0``).
    """
    from scipy.signal import lfilter

    k = np.arange(j.u.size, dtype=float)
    ud = np.interp(np.maximum(k + 0.5 - d / dt_s, j.start), k, j.u)
    a = math.exp(-dt_s / t_c)
    x = np.empty(j.u.size)
    x[0] = x0[0]
    if j.u.size > 1:
        x[1:], _ = lfilter([1.0 - a], [1.0, -a], ud[:-1], zi=[a * x0[0]])
    jump = x0 - x[j.first]
    return x + jump[j.seg] * np.power(a, k - j.start)


def _residuals(p: F64, j: _Joined, dt_s: float) -> F64:  # p = (T, d, b)
    return _simulate_joined(j, dt_s, p[0], p[1], j.y[j.first] - p[2]) + p[2] - j.y


def _ci(value: float, sd: float, q: float) -> tuple[float, float]:
    return (value - q * sd, value + q * sd) if math.isfinite(sd) else (math.nan, math.nan)


def fit_lag(
    segments: Sequence[tuple[F64, F64]], dt_s: float, guess_s: tuple[float, float] = (0.2, 0.02)
) -> LagFit:
    """Fit ``(T, d, b)`` to ``segments`` of (setpoint, response) on a grid of step ``dt_s``.

    Each segment is a pair of equal-length arrays (same unit, e.g. rad). Raises
    :class:`LogError` with fewer than :data:`MIN_FIT_SAMPLES` samples in all.
    """
    from scipy.optimize import least_squares

    segs = [(np.asarray(u, float), np.asarray(y, float)) for u, y in segments if len(u) >= 3]
    n = sum(u.size for u, _ in segs)
    if n < MIN_FIT_SAMPLES:
        raise LogError(f"expected at least {MIN_FIT_SAMPLES} samples for a lag fit, got {n}")
    x0 = np.array([guess_s[0], guess_s[1], 0.0])
    lo = [T_BOUNDS_S[0], D_BOUNDS_S[0], -np.inf]
    hi = [T_BOUNDS_S[1], D_BOUNDS_S[1], np.inf]
    joined = _Joined.of(segs)
    sol = least_squares(
        _residuals, x0, bounds=(lo, hi), args=(joined, dt_s), x_scale=[0.1, 0.02, 0.01],
        xtol=1e-4, ftol=1e-6,
    )  # fmt: skip
    res = sol.fun
    t_c, d, b = (float(v) for v in sol.x)
    tau = integrated_autocorr_time(res)
    n_eff = max(n / tau, 4.0)
    s2 = float(res @ res) / max(n - 3, 1)
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * s2 * (n / n_eff)
    except np.linalg.LinAlgError:
        cov = np.full((3, 3), np.nan)
    q = t_quantile(0.975, n_eff - 3)
    sd_lag = math.sqrt(max(cov[0, 0] + cov[1, 1] + 2 * cov[0, 1], 0.0))
    dev = np.concatenate([y - y.mean() for _, y in segs])
    sst = float(dev @ dev)
    return LagFit(
        time_constant_s=t_c,
        dead_time_s=d,
        offset=b,
        lag_s=t_c + d,
        lag_ci_s=_ci(t_c + d, sd_lag, q),
        time_constant_ci_s=_ci(t_c, math.sqrt(max(cov[0, 0], 0.0)), q),
        dead_time_ci_s=_ci(d, math.sqrt(max(cov[1, 1], 0.0)), q),
        n_samples=n,
        n_eff=n_eff,
        r2=1.0 - float(res @ res) / sst if sst > 0 else math.nan,
        rms_residual=math.sqrt(float(res @ res) / n),
    )


def fitted(segments: Sequence[tuple[F64, F64]], dt_s: float, fit: LagFit) -> list[F64]:
    """The model's response on each segment (for a plot of the fit against the data)."""
    return [
        simulate_lag(np.asarray(u, float), dt_s, fit.time_constant_s, fit.dead_time_s,
                     float(y[0]) - fit.offset) + fit.offset
        for u, y in segments
    ]  # fmt: skip


def model_time_lag_s(time_constant_s: float, dead_time_s: float, freq_hz: float) -> float:
    """The delay of a sinusoid of ``freq_hz`` through the model: ``(atan(w T) + w d) / w``."""
    w = 2 * math.pi * freq_hz
    return (math.atan(w * time_constant_s) + w * dead_time_s) / w


#: The band a stand-in's delay is matched over (Hz): where the position loop's crossover lies.
MATCH_BAND_HZ = (0.5, 2.0)


def matching_delay_s(
    time_constant_s: float,
    dead_time_s: float,
    model_time_constant_s: float,
    band_hz: tuple[float, float] = MATCH_BAND_HZ,
) -> float:
    """The dead time ``delta`` (s, >= 0) that gives a first-order loop of time constant
    ``model_time_constant_s`` the phase of the fitted ``(T, d)`` across ``band_hz``, in least
    squares over 50 frequencies: ``atan(w T_m) + w delta ~ atan(w T) + w d``, linear in
    ``delta``: ``delta = sum w (atan(w T) + w d - atan(w T_m)) / sum w^2``."""
    w = 2 * np.pi * np.linspace(band_hz[0], band_hz[1], 50)
    gap = np.arctan(w * time_constant_s) + w * dead_time_s - np.arctan(w * model_time_constant_s)
    return max(float(np.sum(w * gap) / np.sum(w * w)), 0.0)


def _sine_phase(t_s: F64, x: F64, w: float) -> tuple[float, float]:
    """Amplitude and phase of ``x ~ A sin(w t + phi) + c`` by linear least squares."""
    m = np.column_stack([np.sin(w * t_s), np.cos(w * t_s), np.ones_like(t_s)])
    (a, b, _), *_ = np.linalg.lstsq(m, x, rcond=None)
    return math.hypot(a, b), math.atan2(b, a)


def sine_time_lag_s(t_s: F64, setpoint: F64, response: F64, freq_hz: float) -> tuple[float, float]:
    """Time lag [s] of ``response`` behind a ``freq_hz`` sinusoidal ``setpoint``, and the gain.

    Both are fitted as ``A sin(w t + phi) + c``; the lag is ``(phi_sp - phi_resp) / w``,
    wrapped into ``(-pi, pi]``.
    """
    t = np.asarray(t_s, float)
    if t.size < 10:
        raise LogError(f"expected at least 10 samples for a sine fit, got {t.size}")
    w = 2 * math.pi * freq_hz
    a_sp, ph_sp = _sine_phase(t - t[0], np.asarray(setpoint, float), w)
    a_re, ph_re = _sine_phase(t - t[0], np.asarray(response, float), w)
    dphi = (ph_sp - ph_re + math.pi) % (2 * math.pi) - math.pi
    return dphi / w, (a_re / a_sp if a_sp > 0 else math.nan)
