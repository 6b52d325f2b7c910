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


def settle_time(t_s: ArrayLike, x: ArrayLike, band: float) -> float:
    """First time after which |x| stays within ``band`` (s); 0 if always inside, inf if never."""
    t = np.asarray(t_s, dtype=float)
    outside = np.abs(np.asarray(x, dtype=float)) > band
    if not outside.any():
        return 0.0
    last = int(np.nonzero(outside)[0][-1])
    return float(t[last + 1]) if last + 1 < len(t) else float("inf")


SETTLE_FRACTION = 0.05  # a deviation has settled once it stays within 5 % of its initial value
SETTLE_FLOOR = 0.005  # ... or within 0.005 (f units, m, m/s), whichever is larger


def settle_band(x0: float) -> float:
    """The settle band of a deviation starting at ``x0``: max(5 % of |x0|, 0.005)."""
    return max(SETTLE_FRACTION * abs(x0), SETTLE_FLOOR)


def settle_times(series: dict[str, np.ndarray]) -> dict[str, float]:
    """Settle time (s) of F, Z and V (``series`` with ``t_s``) with :func:`settle_band`, and
    their maximum under ``max``."""
    t = series["t_s"]
    out = {k: settle_time(t, series[k], settle_band(float(series[k][0]))) for k in ("F", "Z", "V")}
    out["max"] = max(out.values())
    return out
