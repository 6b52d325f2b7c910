"""Closed-form guaranteed transients of the structural law (docs/control-law.md section 5).

For S = X' + k X with S' = -alpha S, from X(0) = X0 and S0 = X'(0) + k X0:

    X(t) = X0 e^{-k t} + S0 (e^{-k t} - e^{-alpha t}) / (alpha - k)     (alpha != k)
    X(t) = (X0 + S0 t) e^{-k t}                                         (alpha == k)

The difference quotient is evaluated as ``e^{-k t} * (-expm1(-(alpha - k) t) / (alpha - k))``,
which stays accurate when alpha is close to k (the thesis's 2.06 / 2.07) and reduces to
``t e^{-k t}`` exactly at alpha = k. The speed error decays as V0 e^{-alpha_v t}.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

F64 = NDArray[np.float64]


def _phi(t: F64, eps: float) -> F64:
    """(1 - e^{-eps t}) / eps, accurate for small |eps t| and exact (= t) at eps = 0."""
    if eps == 0.0:
        return t.copy()
    return -np.expm1(-eps * t) / eps


def second_order(t_s: ArrayLike, x0: float, xdot0: float, k: float, alpha: float) -> F64:
    """X(t) of the closed loop X'' + (k + alpha) X' + k alpha X = 0."""
    t = np.asarray(t_s, dtype=float)
    s0 = xdot0 + k * x0
    return np.exp(-k * t) * (x0 + s0 * _phi(t, alpha - k))


def second_order_rate(t_s: ArrayLike, x0: float, xdot0: float, k: float, alpha: float) -> F64:
    """X'(t) of :func:`second_order`."""
    t = np.asarray(t_s, dtype=float)
    s0 = xdot0 + k * x0
    # X = e^{-kt}(x0 + s0 phi), phi' = e^{-(alpha-k) t}
    return np.exp(-k * t) * (-k * (x0 + s0 * _phi(t, alpha - k)) + s0 * np.exp(-(alpha - k) * t))


def first_order(t_s: ArrayLike, v0: float, alpha: float) -> F64:
    """V(t) = V0 e^{-alpha t}."""
    return v0 * np.exp(-alpha * np.asarray(t_s, dtype=float))


#: "Settled", the one definition of ``simulate``, ``design --verify`` and ``analyze``: |X| within
#: max(SETTLE_FRACTION |X(0)|, SETTLE_FLOOR) ...
SETTLE_FRACTION = 0.05
#: ... (f units, m, m/s: the design's 2 cm tolerance; a floor below the steady error and the
#: sensor noise would never be met, and the measured settle time would be the run's length) ...
SETTLE_FLOOR = 0.02
#: ... for at least SETTLE_HOLD_S, or to the end of the data [s].
SETTLE_HOLD_S = 1.0


def settle_time(t_s: ArrayLike, x: ArrayLike, band: float, hold_s: float = SETTLE_HOLD_S) -> float:
    """First time from which |x| stays within ``band`` for ``hold_s`` or to the end of the data
    (s); 0 if always inside, inf if never."""
    t = np.asarray(t_s, dtype=float)
    outside = np.abs(np.asarray(x, dtype=float)) > band
    if not outside.any():
        return 0.0
    out_idx = np.flatnonzero(outside)
    for i in np.flatnonzero(~outside & np.concatenate([[True], outside[:-1]])):
        k = int(np.searchsorted(out_idx, i))
        if k == out_idx.size or t[out_idx[k]] - t[i] >= hold_s:
            return float(t[i])
    return float("inf")


def settle_band(x0: float) -> float:
    """The settle band of a deviation starting at ``x0``: max(5 % of |x0|, SETTLE_FLOOR)."""
    return max(SETTLE_FRACTION * abs(x0), SETTLE_FLOOR)


def settle_times(series: dict[str, np.ndarray]) -> dict[str, float]:
    """Settle time (s) of F, Z and V (``series`` with ``t_s``) with :func:`settle_band` and
    SETTLE_HOLD_S, and their maximum under ``max``: "the measured settle time" wherever it is
    reported."""
    t = series["t_s"]
    out = {k: settle_time(t, series[k], settle_band(float(series[k][0]))) for k in ("F", "Z", "V")}
    out["max"] = max(out.values())
    return out
