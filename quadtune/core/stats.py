"""Means with confidence intervals that account for autocorrelation (numpy only, no IO).

Samples of a steady flight are strongly autocorrelated, so the iid standard error ``s/sqrt(n)``
is far too small. Two estimators of the variance of the mean are offered:

- ``"iat"``: the integrated autocorrelation time ``tau = 1 + 2 sum_k rho_k``, summed with
  Geyer's (1992) initial positive sequence, with ``n_eff = n / tau``;
- ``"batch"``: non-overlapping batch means, ``floor(sqrt(n))`` samples per batch.

The interval is ``mean -/+ t_{nu, (1+level)/2} * s / sqrt(n_eff)``, with Student-t degrees of
freedom ``nu = n_eff - 1`` (iat) or ``batches - 1`` (batch).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["MeanCI", "mean_ci", "integrated_autocorr_time", "student_t_quantile"]


@dataclass(frozen=True)
class MeanCI:
    """A sample mean with its confidence interval, in the samples' unit."""

    mean: float
    ci_low: float
    ci_high: float
    n: int
    n_eff: float
    method: str
    level: float = 0.95

    @property
    def half_width(self) -> float:
        return 0.5 * (self.ci_high - self.ci_low)

    def scaled(self, factor: float) -> MeanCI:
        """The same estimate in another unit (``factor`` > 0, e.g. rad -> deg)."""
        return MeanCI(
            self.mean * factor,
            self.ci_low * factor,
            self.ci_high * factor,
            self.n,
            self.n_eff,
            self.method,
            self.level,
        )


def _t_cdf_upper_half(t: float, nu: float) -> float:
    """P(0 < T < t) for Student's t, by Simpson's rule on 2001 points (error < 1e-7 here)."""
    x = np.linspace(0.0, t, 2001)
    log_c = math.lgamma((nu + 1) / 2) - math.lgamma(nu / 2) - 0.5 * math.log(nu * math.pi)
    pdf = np.exp(log_c - (nu + 1) / 2 * np.log1p(x * x / nu))
    h = t / 2000
    return float(h / 3 * (pdf[0] + pdf[-1] + 4 * pdf[1:-1:2].sum() + 2 * pdf[2:-1:2].sum()))


def student_t_quantile(p: float, nu: float) -> float:
    """Quantile of Student's t with ``nu`` (real, >= 1) degrees of freedom; ``nu < 1`` gives inf.

    Closed forms for nu = 1, 2; bisection on the numerically integrated CDF below 30; a
    Cornish-Fisher expansion in 1/nu (error < 1e-4) from 30 on.
    """
    if nu < 1:
        return math.inf
    if p < 0.5:
        return -student_t_quantile(1 - p, nu)
    if nu == 1:
        return math.tan(math.pi * (p - 0.5))
    if nu == 2:
        return 2 * (p - 0.5) * math.sqrt(2 / (4 * p * (1 - p)))
    z = NormalDist().inv_cdf(p)
    if nu < 30:
        lo, hi = z, z * 10 + 10
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _t_cdf_upper_half(mid, nu) < p - 0.5 else (lo, mid)
        return 0.5 * (lo + hi)
    z3, z5, z7, z9 = z**3, z**5, z**7, z**9
    return (
        z
        + (z3 + z) / (4 * nu)
        + (5 * z5 + 16 * z3 + 3 * z) / (96 * nu**2)
        + (3 * z7 + 19 * z5 + 17 * z3 - 15 * z) / (384 * nu**3)
        + (79 * z9 + 776 * z7 + 1482 * z5 - 1920 * z3 - 945 * z) / (92160 * nu**4)
    )


def _autocorr(x: np.ndarray) -> np.ndarray:
    """Normalised autocorrelation rho_k, k = 0..n-1 (biased estimator, via FFT)."""
    n = x.size
    d = x - x.mean()
    size = 1 << (2 * n - 1).bit_length()
    f = np.fft.rfft(d, size)
    acov = np.fft.irfft(f * np.conj(f), size)[:n]
    if not acov[0] > 0:  # deviations lost to rounding: treat as uncorrelated
        return np.concatenate([[1.0], np.zeros(n - 1)])
    return acov / acov[0]


def integrated_autocorr_time(x: ArrayLike) -> float:
    """Integrated autocorrelation time ``tau`` (in samples) by Geyer's initial positive sequence.

    Pairs ``Gamma_m = rho_2m + rho_2m+1`` are summed while positive and made monotone
    non-increasing; ``tau = -1 + 2 sum Gamma_m``. Returns 1 for a constant series.
    """
    a = np.asarray(x, dtype=float)
    if a.size < 4 or np.ptp(a) == 0:
        return 1.0
    rho = _autocorr(a)
    m = rho.size // 2
    gamma = rho[: 2 * m : 2] + rho[1 : 2 * m : 2]
    neg = np.flatnonzero(gamma <= 0)
    gamma = gamma[: neg[0]] if neg.size else gamma
    gamma = np.minimum.accumulate(gamma)
    return float(max(-1.0 + 2.0 * gamma.sum(), 1.0 / a.size))


def mean_ci(x: ArrayLike, *, level: float = 0.95, method: str = "iat") -> MeanCI:
    """Mean of ``x`` with a ``level`` confidence interval accounting for autocorrelation.

    Non-finite samples are dropped. ``method`` is ``"iat"``, ``"batch"`` or ``"iid"`` (the naive
    interval, for comparison). With fewer than 2 samples the interval is NaN.
    """
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    a = np.asarray(x, dtype=float).ravel()
    a = a[np.isfinite(a)]
    n = int(a.size)
    if n == 0:
        return MeanCI(math.nan, math.nan, math.nan, 0, 0.0, method, level)
    mean = float(a.mean())
    if n < 2:
        return MeanCI(mean, math.nan, math.nan, n, float(n), method, level)
    var = float(a.var(ddof=1))
    if method not in ("iid", "iat", "batch"):
        raise ValueError(f"method must be 'iat', 'batch' or 'iid', got {method!r}")
    if not var > 0:  # a constant series: the mean is exact
        return MeanCI(mean, mean, mean, n, float(n), method, level)
    if method == "iid":
        n_eff, nu = float(n), n - 1.0
    elif method == "iat":
        n_eff = min(float(n), n / integrated_autocorr_time(a))
        nu = n_eff - 1.0
    elif method == "batch":
        size = max(int(math.isqrt(n)), 1)
        batches = n // size
        if batches < 2:
            return MeanCI(mean, math.nan, math.nan, n, float(n), method, level)
        bm = a[: batches * size].reshape(batches, size).mean(axis=1)
        var_mean = float(bm.var(ddof=1)) / batches
        n_eff = min(float(n), var / var_mean) if var_mean > 0 else float(n)
        nu = batches - 1.0
    else:
        raise ValueError(f"method must be 'iat', 'batch' or 'iid', got {method!r}")
    half = student_t_quantile(0.5 + level / 2, nu) * math.sqrt(var / n_eff) if var > 0 else 0.0
    return MeanCI(mean, mean - half, mean + half, n, n_eff, method, level)
