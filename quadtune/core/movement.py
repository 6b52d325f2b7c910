"""Piecewise-constant z_ref(x, y) and v_ref(x, y): a default plus an ordered list of regions.

The regions are flattened into a table (one row per region, see :func:`region_table`) and
looked up by :func:`region_refs`, plain float code that the simulator also compiles.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from quadtune.core.params import Movement, Region

F64 = NDArray[np.float64]

# region table columns
R_KIND, R_Z, R_V, R_NX, R_NY, R_OFF, R_X0, R_X1, R_Y0, R_Y1, R_VSTART, R_VCOUNT = range(12)
R_SIZE = 12
KIND_HALFPLANE, KIND_BOX, KIND_POLYGON = 0.0, 1.0, 2.0
_KINDS = {"halfplane": KIND_HALFPLANE, "box": KIND_BOX, "polygon": KIND_POLYGON}


def region_table(regions: Sequence[Region]) -> tuple[list[list[float]], list[list[float]]]:
    """(rows, vertices): one row of R_SIZE floats per region (NaN: the default reference),
    and the polygon vertices (north, east; m) the rows point into."""
    rows: list[list[float]] = []
    verts: list[list[float]] = []
    for r in regions:
        row = [0.0] * R_SIZE
        row[R_KIND] = _KINDS[r.kind]
        row[R_Z] = math.nan if r.z_ref_m is None else r.z_ref_m
        row[R_V] = math.nan if r.v_ref_m_s is None else r.v_ref_m_s
        row[R_NX], row[R_NY] = r.normal
        row[R_OFF] = r.offset_m
        row[R_X0], row[R_X1], row[R_Y0], row[R_Y1] = r.box_m
        row[R_VSTART], row[R_VCOUNT] = float(len(verts)), float(len(r.vertices_m))
        verts += [[vx, vy] for vx, vy in r.vertices_m]
        rows.append(row)
    return rows, verts


def _inside(row, verts, x: float, y: float) -> bool:  # type: ignore[no-untyped-def]
    kind = row[R_KIND]
    if kind == KIND_HALFPLANE:
        return row[R_NX] * x + row[R_NY] * y >= row[R_OFF]
    if kind == KIND_BOX:
        return row[R_X0] <= x <= row[R_X1] and row[R_Y0] <= y <= row[R_Y1]
    inside = False
    start, n = int(row[R_VSTART]), int(row[R_VCOUNT])
    j = n - 1
    for i in range(n):  # ray casting along +y
        xi, yi = verts[start + i][0], verts[start + i][1]
        xj, yj = verts[start + j][0], verts[start + j][1]
        if (xi > x) != (xj > x) and y < (yj - yi) * (x - xi) / (xj - xi) + yi:
            inside = not inside
        j = i
    return inside


def region_refs(  # type: ignore[no-untyped-def]
    x: float, y: float, rows, verts, z_ref_m: float, v_ref_m_s: float
) -> tuple[float, float]:
    """(z_ref_m, v_ref_m_s) at (x, y): the first region containing it wins, else the defaults.

    ``rows``/``verts`` from :func:`region_table` (lists, or 2-D float arrays when compiled).
    """
    for k in range(len(rows)):
        row = rows[k]
        if _inside(row, verts, x, y):
            z = z_ref_m if math.isnan(row[R_Z]) else row[R_Z]
            v = v_ref_m_s if math.isnan(row[R_V]) else row[R_V]
            return z, v
    return z_ref_m, v_ref_m_s


class MovementField:
    """z_ref (height, positive up, m) and v_ref (m/s) at a horizontal position (north, east)."""

    def __init__(self, movement: Movement) -> None:
        self.movement = movement
        self._regions = movement.regions
        self.rows, self.verts = region_table(movement.regions)

    def refs_s(self, x: float, y: float) -> tuple[float, float]:
        """(z_ref_m, v_ref_m_s) at one point; the first region containing it wins."""
        m = self.movement
        if not self.rows:
            return m.z_ref_m, m.v_ref_m_s
        return region_refs(x, y, self.rows, self.verts, m.z_ref_m, m.v_ref_m_s)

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
    rows, verts = region_table(regions)
    for i, row in enumerate(rows):
        if _inside(row, verts, x, y):
            return i
    return -1
