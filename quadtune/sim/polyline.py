"""The nearest points on a traced curve's polyline, compiled by numba (the polyline search
:func:`quadtune.core.trajectory.build_curve` takes)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def nearest_on_polyline(poly: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Nearest points on a polyline (M, 2) to points (N, 2): bit for bit the brute-force
    search of :mod:`quadtune.core.trajectory` (same formulas, first segment on ties), but only
    segments that can be nearest are measured: one is skipped when its midpoint is farther than
    the best distance so far (from the previous point's neighbourhood) plus half its length."""
    m, n = poly.shape[0] - 1, pts.shape[0]
    ax, ay = poly[:-1, 0], poly[:-1, 1]
    abx, aby = poly[1:, 0] - ax, poly[1:, 1] - ay
    ab2 = np.maximum(abx * abx + aby * aby, 1e-300)
    mx, my = ax + 0.5 * abx, ay + 0.5 * aby
    half = 0.5 * np.sqrt(abx * abx + aby * aby)
    out = np.empty((n, 2))
    prev = 0
    for i in range(n):
        qx, qy = pts[i, 0], pts[i, 1]
        bound = np.inf
        for k in range(max(0, prev - 8), min(m, prev + 9)):
            bound = min(bound, _seg_d2(qx, qy, ax[k], ay[k], abx[k], aby[k], ab2[k])[0])
        r = math.sqrt(bound) * (1.0 + 1e-9) + 1e-12
        best, best_d2, fx, fy = 0, np.inf, np.nan, np.nan
        for k in range(m):
            dx, dy, lim = qx - mx[k], qy - my[k], r + half[k]
            if dx * dx + dy * dy > lim * lim:
                continue
            d2, x, y = _seg_d2(qx, qy, ax[k], ay[k], abx[k], aby[k], ab2[k])
            if d2 < best_d2:
                best, best_d2, fx, fy = k, d2, x, y
        if not best_d2 < np.inf:  # a NaN point: what the brute force returns
            _, fx, fy = _seg_d2(qx, qy, ax[0], ay[0], abx[0], aby[0], ab2[0])
        out[i, 0], out[i, 1] = fx, fy
        prev = best
    return out


@njit(cache=True, nogil=True)
def _seg_d2(
    qx: float, qy: float, ax: float, ay: float, abx: float, aby: float, ab2: float
) -> tuple[float, float, float]:
    t = ((qx - ax) * abx + (qy - ay) * aby) / ab2
    t = min(max(t, 0.0), 1.0) if t == t else t
    fx, fy = ax + t * abx, ay + t * aby
    return (qx - fx) ** 2 + (qy - fy) ** 2, fx, fy
