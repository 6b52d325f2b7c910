"""Piecewise-constant z_ref(x, y) and v_ref(x, y): a default plus an ordered list of regions."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from quadtune.core.params import Movement, Region

F64 = NDArray[np.float64]


def _inside_s(r: Region, x: float, y: float) -> bool:
    if r.kind == "halfplane":
        return r.normal[0] * x + r.normal[1] * y >= r.offset_m
    if r.kind == "box":
        x0, x1, y0, y1 = r.box_m
        return x0 <= x <= x1 and y0 <= y <= y1
    inside = False
    v = r.vertices_m
    j = len(v) - 1
    for i in range(len(v)):  # ray casting along +y
        (xi, yi), (xj, yj) = v[i], v[j]
        if (xi > x) != (xj > x) and y < (yj - yi) * (x - xi) / (xj - xi) + yi:
            inside = not inside
        j = i
    return inside


class MovementField:
    """z_ref (height, positive up, m) and v_ref (m/s) at a horizontal position (north, east)."""

    def __init__(self, movement: Movement) -> None:
        self.movement = movement
        self._regions = movement.regions

    def refs_s(self, x: float, y: float) -> tuple[float, float]:
        """(z_ref_m, v_ref_m_s) at one point; the first region containing it wins."""
        m = self.movement
        for r in self._regions:
            if _inside_s(r, x, y):
                z = m.z_ref_m if r.z_ref_m is None else r.z_ref_m
                v = m.v_ref_m_s if r.v_ref_m_s is None else r.v_ref_m_s
                return z, v
        return m.z_ref_m, m.v_ref_m_s

    def refs(self, x: F64, y: F64) -> tuple[F64, F64]:
        """(z_ref_m, v_ref_m_s) arrays at many points."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if not self._regions:
            shape = np.broadcast(x, y).shape
            return (np.full(shape, self.movement.z_ref_m), np.full(shape, self.movement.v_ref_m_s))
        pairs = [self.refs_s(float(a), float(b)) for a, b in zip(x.ravel(), y.ravel(), strict=True)]
        out = np.array(pairs, dtype=float).reshape(x.shape + (2,))
        return out[..., 0], out[..., 1]


def region_index_s(regions: tuple[Region, ...], x: float, y: float) -> int:
    """Index of the first region containing (x, y) (north, east, m), or -1 for the default."""
    for i, r in enumerate(regions):
        if _inside_s(r, x, y):
            return i
    return -1
