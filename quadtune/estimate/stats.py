"""Means with confidence intervals that account for autocorrelation (numpy and scipy, no IO).

Samples of a steady flight are strongly autocorrelated, so the iid standard error ``s/sqrt(n)``
is far too small. Two estimators of the variance of the mean are offered:

- ``"iat"``: the integrated autocorrelation time ``tau = 1 + 2 sum_k rho_k``, summed with
  Geyer's (1992) initial positive sequence, with ``n_eff = n / tau``;
- ``"batch"``: non-overlapping batch means, ``floor(sqrt(n))`` samples per batch.

The interval is ``mean -/+ t_{nu, (1+level)/2} * s / sqrt(n_eff)``, with Student-t degrees of
freedom ``nu = n_eff - 1`` (iat) or ``batches - 1`` (batch), the quantile from
``scipy.stats.t``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Generic, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadtune.core.errors import LogError

F64 = NDArray[np.float64]

__all__ = [
    "MIN_SAMPLES",
    "MeanCI",
    "integrated_autocorr_time",
    "mean_ci",
    "mean_ci_columns",
    "t_quantile",
]

#: Minimum number of samples behind a per-column estimate (:func:`mean_ci_columns`).
MIN_SAMPLES = 10


V = TypeVar("V", float, F64)


@dataclass(frozen=True)
class MeanCI(Generic[V]):
    """A sample mean with its confidence interval, in the samples' unit.

    ``V`` is ``float`` for one signal (:func:`mean_ci`) or a float array of shape ``(k,)``, one
    entry per column (:func:`mean_ci_columns`); ``n`` is the number of samples used.
    """

    mean: V
    ci_low: V
    ci_high: V
    n: int
    n_eff: V
    method: str = "iat"
    level: float = 0.95

    @property
    def half_width(self) -> V:
        return 0.5 * (self.ci_high - self.ci_low)

    def scaled(self, factor: float | ArrayLike) -> MeanCI[V]:
        """The same estimate times ``factor`` (per column); a negative factor swaps the bounds."""
        f = np.asarray(factor, dtype=float)
        lo, hi = self.ci_low * f, self.ci_high * f
        return self._with(self.mean * f, np.minimum(lo, hi), np.maximum(lo, hi))

    def shifted(self, offset: float | ArrayLike) -> MeanCI[V]:
        """The same estimate plus a known constant (per column)."""
        o = np.asarray(offset, dtype=float)
        return self._with(self.mean + o, self.ci_low + o, self.ci_high + o)

    def _with(self, mean: Any, low: Any, high: Any) -> MeanCI[V]:
        conv = float if isinstance(self.mean, float) else np.asarray
        return replace(self, mean=conv(mean), ci_low=conv(low), ci_high=conv(high))


def t_quantile(p: float, nu: float) -> float:
    """Quantile ``p`` of Student's t with ``nu`` (real) degrees of freedom; ``nu < 1`` gives inf."""
    from scipy.stats import t

    return math.inf if nu < 1 else float(t.ppf(p, nu))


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
    half = t_quantile(0.5 + level / 2, nu) * math.sqrt(var / n_eff) if var > 0 else 0.0
    return MeanCI(mean, mean - half, mean + half, n, n_eff, method, level)


def mean_ci_columns(x: ArrayLike) -> MeanCI[F64]:
    """Mean and autocorrelation-aware 95 % CI of each column of ``x`` (N,) or (N, k)."""
    a = np.asarray(x, dtype=float)
    cols = a.reshape(a.shape[0], -1) if a.ndim else a.reshape(1, 1)
    n = cols.shape[0]
    if n < MIN_SAMPLES:
        raise LogError(f"expected at least {MIN_SAMPLES} samples for a mean, got {n}")
    if not np.isfinite(cols).all():
        raise LogError(f"expected finite samples, got {int((~np.isfinite(cols)).sum())} NaN/inf")
    per = [mean_ci(cols[:, j]) for j in range(cols.shape[1])]
    return MeanCI(
        np.array([r.mean for r in per]),
        np.array([r.ci_low for r in per]),
        np.array([r.ci_high for r in per]),
        n,
        np.array([r.n_eff for r in per]),
    )
