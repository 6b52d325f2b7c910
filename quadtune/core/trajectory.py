"""The path: a planar curve f(x, y) = 0 with exact derivatives, its sampling and its checks.

x is north and y east (m), as in PX4's local frame. Built-in shapes are written as formulas and
go through the same symbolic machinery as user expressions (:mod:`quadtune.core.expr`), so every
shape has exact first and second derivatives.

At build time the curve is traced by predictor-corrector continuation into a dense, ordered
polyline, and the thesis's constraints (docs/control-law.md section 2) are checked on it:

- the gradient must not vanish on the path;
- a closed curve must not cross itself (segment intersections of the dense sampling).

The polyline then seeds exact Euclidean distance queries (:meth:`Curve.distance_m`), refined by
Newton iterations onto f = 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from quadtune.core import expr
from quadtune.core.errors import TrajectoryError
from quadtune.core.params import Trajectory

F64 = NDArray[np.float64]
PolylineSearch = Callable[[F64, F64], F64]  # (polyline (M, 2), points (N, 2)) -> feet (N, 2)
_GRID = 181  # zero-crossing search grid per axis
T = TypeVar("T", float, F64)

_TURN_PER_STEP_RAD = 0.005  # tracing step bounded by curvature: at most this turn per step


def shape_formula(spec: Trajectory) -> str:
    """The formula f(x, y) of a configured shape (distance-like scaling where possible)."""
    if spec.shape == "expression":
        return str(spec.expression)
    if spec.shape == "circle":
        cx, cy = spec.center_m
        r = spec.radius_m
        if spec.form == "squared":
            return f"(x - {cx!r})**2 + (y - {cy!r})**2 - {r * r!r}"
        return f"sqrt((x - {cx!r})**2 + (y - {cy!r})**2) - {r!r}"
    if spec.shape == "line":
        h = math.radians(spec.heading_deg)
        px, py = spec.point_m
        return f"{-math.sin(h)!r} * (x - {px!r}) + {math.cos(h)!r} * (y - {py!r})"
    cx, cy = spec.center_m
    a, b = spec.semi_axes_m
    rot = math.radians(spec.rotation_deg)
    c, s = math.cos(rot), math.sin(rot)
    u = f"({c!r} * (x - {cx!r}) + {s!r} * (y - {cy!r}))"
    v = f"({-s!r} * (x - {cx!r}) + {c!r} * (y - {cy!r}))"
    scale = math.sqrt(a * b)
    if spec.shape == "ellipse":
        return f"{scale!r} * (sqrt(({u} / {a!r})**2 + ({v} / {b!r})**2) - 1)"
    n = spec.exponent
    return f"{scale!r} * ((abs({u} / {a!r})**{n!r} + abs({v} / {b!r})**{n!r})**{1 / n!r} - 1)"


def level_curvature(fx: T, fy: T, fxx: T, fxy: T, fyy: T) -> T:
    """Signed curvature (1/m) of the level curve of f, from its first and second derivatives.

    ``(fy^2 fxx - 2 fx fy fxy + fx^2 fyy) / |grad f|^3``: positive where the curve bends away
    from ``grad f`` (docs/control-law.md section 8). Floats or arrays alike.
    """
    return (fy * fy * fxx - 2 * fx * fy * fxy + fx * fx * fyy) / (fx * fx + fy * fy) ** 1.5


class Curve:
    """f(x, y) with exact derivatives, a dense ordered sampling and distance queries."""

    def __init__(
        self,
        formula: str,
        bounds_m: tuple[float, float, float, float],
        start_hint_m: tuple[float, float] | None = None,
        where: str = "trajectory",
        polyline_search: PolylineSearch | None = None,
    ) -> None:
        self.formula = formula
        # nearest points on the dense polyline: any function with the result of
        # _nearest_on_polyline (the simulator passes a compiled one)
        self._nearest = polyline_search or _nearest_on_polyline
        self.bounds_m = bounds_m
        self.where = where
        node = expr.parse(formula, f"{where}.expression")
        fx, fy = expr.diff(node, "x"), expr.diff(node, "y")
        nodes = (node, fx, fy, expr.diff(fx, "x"), expr.diff(fx, "y"), expr.diff(fy, "y"))
        self.nodes = nodes  # f and its derivatives f_x, f_y, f_xx, f_xy, f_yy
        self._tape = expr.compile_tape(nodes)
        self._tape1 = expr.compile_tape(nodes[:3])
        self._node = node
        self._tape4: Callable[[Any, Any], tuple[Any, ...]] | None = None
        self._vtape = expr.compile_tape(nodes, vectorised=True)
        self._vtape0 = expr.compile_tape(nodes[:1], vectorised=True)
        self.points_m, self.closed = _trace(self, start_hint_m)
        self._check_gradient()
        if self.closed:
            _check_self_crossing(self)
        seg = np.diff(self.points_m, axis=0)
        self.length_m = float(np.hypot(seg[:, 0], seg[:, 1]).sum())
        self._orientation = _orientation(self.points_m) if self.closed else 0.0

    # --- evaluation ------------------------------------------------------------------------------
    def eval_s(self, x: float, y: float) -> tuple[float, float, float, float, float, float]:
        """(f, f_x, f_y, f_xx, f_xy, f_yy) at one point (floats)."""
        f, fx, fy, fxx, fxy, fyy = self._tape(x, y)
        return f, fx, fy, fxx, fxy, fyy

    def derivatives4_s(self, x: float, y: float) -> tuple[float, ...]:
        """f and its partial derivatives up to 4th order at one point, in the order
        f, fx, fy, fxx, fxy, fyy, fxxx, fxxy, fxyy, fyyy, fxxxx, fxxxy, fxxyy, fxyyy, fyyyy
        (exact, symbolic; compiled on first use)."""
        if self._tape4 is None:
            self._tape4 = expr.compile_tape(derivative_nodes(self._node, 4))
        return tuple(float(v) for v in self._tape4(x, y))

    def eval(self, x: F64, y: F64) -> F64:
        """Stacked (6, N) array of f and its derivatives at many points."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        zeros = np.zeros(np.broadcast(x, y).shape)
        with np.errstate(all="ignore"):
            return np.stack([np.asarray(v, dtype=float) + zeros for v in self._vtape(x, y)])

    def value(self, x: F64, y: F64) -> F64:
        """f at many points."""
        with np.errstate(all="ignore"):
            return np.asarray(self._vtape0(x, y)[0], dtype=float) + np.zeros(np.shape(x))

    def curvature(self, x: F64, y: F64) -> F64:
        """Curvature (1/m) of the level curve of f at each point (docs/control-law.md section 8)."""
        f, fx, fy, fxx, fxy, fyy = self.eval(x, y)
        with np.errstate(all="ignore"):
            return np.abs(level_curvature(fx, fy, fxx, fxy, fyy))

    def sigma(self, direction: str) -> float:
        """Sign of the tangent J grad f / |grad f| that travels ``direction``.

        Closed curves: 'ccw'/'cw' as seen from above (from the traced orientation, whatever the
        sign of f). Open curves: 'ccw' keeps f > 0 on the right of the direction of travel,
        which for a line is along ``heading_deg``.
        """
        if direction not in ("ccw", "cw"):
            raise TrajectoryError(
                f"{self.where}: direction must be 'ccw' or 'cw', got {direction!r}"
            )
        cw = 1.0 if self._orientation >= 0 or not self.closed else -1.0
        if not self.closed:
            return -1.0 if direction == "ccw" else 1.0
        return cw if direction == "cw" else -cw

    # --- geometry ---------------------------------------------------------------------------------
    def project(self, pos_ne_m: F64) -> F64:
        """Nearest points on the curve (N, 2) to points (N, 2): the exact Euclidean foot.

        Seeded by the dense polyline, then Newton on the Lagrange conditions
        q - p + lam grad f(q) = 0, f(q) = 0 (quadratic convergence).
        """
        p = np.atleast_2d(np.asarray(pos_ne_m, dtype=float))
        q0 = self._nearest(self.points_m, p)
        q = q0.copy()
        _, fx, fy = self.eval(q[:, 0], q[:, 1])[:3]
        g2 = np.maximum(fx * fx + fy * fy, 1e-300)
        lam = ((p[:, 0] - q[:, 0]) * fx + (p[:, 1] - q[:, 1]) * fy) / g2
        for _ in range(12):
            f, fx, fy, fxx, fxy, fyy = self.eval(q[:, 0], q[:, 1])
            r0 = q[:, 0] - p[:, 0] + lam * fx
            r1 = q[:, 1] - p[:, 1] + lam * fy
            dx, dy, dlam = _newton_step(1 + lam * fxx, lam * fxy, 1 + lam * fyy, fx, fy, r0, r1, f)
            q = q + np.stack([dx, dy], axis=1)
            lam = lam + dlam
        # keep the polyline foot wherever Newton wandered off (another branch, or no progress)
        d_new = np.hypot(*(p - q).T)
        d_old = np.hypot(*(p - q0).T)
        # the chord of the polyline may sit up to its sagitta (~1e-6 m) nearer than the curve
        bad = ~np.isfinite(d_new) | (d_new > d_old + 1e-5) | (np.abs(self.value(*q.T)) > 1e-9)
        q[bad] = _newton_onto(self, q0[bad], 4)
        return q

    def distance_m(self, pos_ne_m: F64) -> F64:
        """Exact Euclidean distance (m) from each point (N, 2) to the curve."""
        p = np.atleast_2d(np.asarray(pos_ne_m, dtype=float))
        q = self.project(p)
        return np.hypot(p[:, 0] - q[:, 0], p[:, 1] - q[:, 1])

    def arc_position_m(self, pos_ne_m: F64) -> F64:
        """Arc length [m] from the traced start to the polyline foot of each point (N, 2), along
        the traced direction (see :meth:`trace_sign`); in ``[0, length_m]``."""
        p = np.atleast_2d(np.asarray(pos_ne_m, dtype=float))
        return _polyline_foot(self.points_m, p)[1]

    def trace_sign(self, direction: str) -> float:
        """+1 if the traced polyline runs in the direction of travel ``direction``, else -1."""
        tau = self.tangent(self.points_m[:1], self.sigma(direction))[0]
        return 1.0 if float(tau @ (self.points_m[1] - self.points_m[0])) >= 0 else -1.0

    def tangent(self, pos_ne_m: F64, sigma: float) -> F64:
        """Unit tangent sigma J grad f / |grad f| (N, 2) at points (N, 2)."""
        p = np.atleast_2d(np.asarray(pos_ne_m, dtype=float))
        _, fx, fy = self.eval(p[:, 0], p[:, 1])[:3]
        g = np.hypot(fx, fy)
        return sigma * np.stack([-fy / g, fx / g], axis=1)

    def _check_gradient(self) -> None:
        _, fx, fy = self.eval(self.points_m[:, 0], self.points_m[:, 1])[:3]
        g = np.hypot(fx, fy)
        scale = float(np.median(g))
        i = int(np.argmin(g))
        if not np.isfinite(g).all() or g[i] <= 1e-6 * max(scale, 1e-12):
            x, y = self.points_m[i]
            raise TrajectoryError(
                f"{self.where}: the gradient of f vanishes on the path near x={x:.4g}, y={y:.4g} m "
                f"(|grad f| = {g[i]:.3g}); the law needs grad f != 0 on f = 0"
            )


def _newton_step(
    a: F64, b: F64, c: F64, fx: F64, fy: F64, r0: F64, r1: F64, r2: F64
) -> tuple[F64, F64, F64]:
    """Solve [[a, b, fx], [b, c, fy], [fx, fy, 0]] s = -r for each point (Cramer's rule, in
    closed form: one pass of array arithmetic, not a batched LAPACK call); s = 0 where the
    matrix is singular."""
    with np.errstate(all="ignore"):
        m00, m01, m02 = -fy * fy, fx * fy, b * fy - c * fx  # the cofactors (symmetric)
        m11, m12, m22 = -fx * fx, b * fx - a * fy, a * c - b * b
        det = a * m00 + b * m01 + fx * m02
        ok = np.abs(det) > 1e-300
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s0 = -(m00 * r0 + m01 * r1 + m02 * r2) * inv
        s1 = -(m01 * r0 + m11 * r1 + m12 * r2) * inv
        s2 = -(m02 * r0 + m12 * r1 + m22 * r2) * inv
    return s0, s1, s2


def derivative_nodes(node: expr.Node, order: int) -> tuple[expr.Node, ...]:
    """f and all its partial derivatives up to ``order``: per order, x-derivatives first
    (order 2: fxx, fxy, fyy), so the order-k block is d^k f / dx^(k-j) dy^j for j = 0..k."""
    out = [node]
    block = [node]
    for _ in range(order):
        block = [expr.diff(block[0], "x")] + [expr.diff(n, "y") for n in block]
        out += block
    return tuple(out)


def build_curve(
    spec: Trajectory,
    start_hint_m: tuple[float, float] | None = None,
    polyline_search: PolylineSearch | None = None,
) -> Curve:
    """The Curve of a configured trajectory; raises TrajectoryError on a broken constraint."""
    return Curve(shape_formula(spec), spec.bounds_m, start_hint_m, polyline_search=polyline_search)


# --- tracing ----------------------------------------------------------------


def _newton_onto(curve: Curve, q: F64, iterations: int) -> F64:
    """Move points onto f = 0 along the gradient (Newton)."""
    for _ in range(iterations):
        f, fx, fy = curve.eval(q[:, 0], q[:, 1])[:3]
        g2 = fx * fx + fy * fy
        g2 = np.where(g2 > 0, g2, 1.0)
        q = q - np.stack([f * fx / g2, f * fy / g2], axis=1)
    return q


def _newton_onto_s(curve: Curve, q: F64, iterations: int) -> F64:
    x, y = float(q[0]), float(q[1])
    for _ in range(iterations):
        f, fx, fy = curve._tape1(x, y)
        g2 = fx * fx + fy * fy
        if not g2 > 0:
            break
        x, y = x - f * fx / g2, y - f * fy / g2
    return np.array([x, y])


def _find_start(curve: Curve, hint: tuple[float, float] | None) -> F64:
    x0, x1, y0, y1 = curve.bounds_m
    xs, ys = np.linspace(x0, x1, _GRID), np.linspace(y0, y1, _GRID)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    f = curve.value(gx, gy)
    cands = []
    for axis in (0, 1):
        a = f[:-1, :] if axis == 0 else f[:, :-1]
        b = f[1:, :] if axis == 0 else f[:, 1:]
        mask = np.isfinite(a) & np.isfinite(b) & (np.sign(a) != np.sign(b))
        w = np.where(mask, a / np.where(mask, a - b, 1.0), 0.0)
        pa = (gx[:-1, :], gy[:-1, :]) if axis == 0 else (gx[:, :-1], gy[:, :-1])
        pb = (gx[1:, :], gy[1:, :]) if axis == 0 else (gx[:, 1:], gy[:, 1:])
        cx = pa[0] + w * (pb[0] - pa[0])
        cy = pa[1] + w * (pb[1] - pa[1])
        cands.append(np.stack([cx[mask], cy[mask]], axis=1))
    pts = np.concatenate(cands)
    if len(pts) == 0:
        raise TrajectoryError(
            f"{curve.where}: f = {curve.formula} has no zero crossing inside bounds_m "
            f"{curve.bounds_m}; the curve is outside them, or f touches 0 without crossing "
            "(which means a vanishing gradient)"
        )
    ref = np.array(hint if hint is not None else ((x0 + x1) / 2, (y0 + y1) / 2))
    best = pts[np.argmin(np.hypot(pts[:, 0] - ref[0], pts[:, 1] - ref[1]))]
    return _newton_onto(curve, best[None, :], 30)[0]


def _trace(curve: Curve, hint: tuple[float, float] | None) -> tuple[F64, bool]:
    start = _find_start(curve, hint)
    x0, x1, y0, y1 = curve.bounds_m
    h_max = min(x1 - x0, y1 - y0) / 400.0
    fwd, closed = _march(curve, start, +1.0, h_max)
    if closed:
        return fwd, True
    back, _ = _march(curve, start, -1.0, h_max)
    return np.concatenate([back[::-1], fwd[1:]]), False


def _march(curve: Curve, start: F64, sign: float, h_max: float) -> tuple[F64, bool]:
    x0, x1, y0, y1 = curve.bounds_m
    p = start.copy()
    pts = [p.copy()]
    travelled = 0.0
    for _ in range(200_000):
        f, fx, fy, fxx, fxy, fyy = curve.eval_s(float(p[0]), float(p[1]))
        g = math.hypot(fx, fy)
        if not g > 0.0:
            raise TrajectoryError(
                f"{curve.where}: the gradient of f vanishes on the path near "
                f"x={p[0]:.4g}, y={p[1]:.4g} m; the law needs grad f != 0 on f = 0"
            )
        kappa = abs(level_curvature(fx, fy, fxx, fxy, fyy))
        h = min(h_max, _TURN_PER_STEP_RAD / kappa) if kappa > 0 else h_max
        h = max(h, 1e-6)
        t = np.array([-fy, fx]) * (sign / g)
        q = _newton_onto_s(curve, p + h * t, 3)
        if not np.isfinite(q).all() or np.hypot(*(q - p)) > 3 * h:
            raise TrajectoryError(
                f"{curve.where}: cannot follow f = 0 near x={p[0]:.4g}, y={p[1]:.4g} m "
                "(the curve turns too sharply or the gradient nearly vanishes there)"
            )
        travelled += float(np.hypot(*(q - p)))
        if travelled > 4 * h and np.hypot(*(q - start)) < 1.5 * h:
            pts.append(start.copy())
            return np.array(pts), True
        pts.append(q)
        p = q
        if not (x0 <= p[0] <= x1 and y0 <= p[1] <= y1):
            return np.array(pts), False
    raise TrajectoryError(f"{curve.where}: the curve neither closes nor leaves bounds_m")


def _orientation(points: F64) -> float:
    """Shoelace area in (north, east); positive means clockwise seen from above."""
    x, y = points[:, 0], points[:, 1]
    return float(0.5 * np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


def _check_self_crossing(curve: Curve) -> None:
    pts = curve.points_m
    step = max(1, len(pts) // 3000)
    p = pts[::step]
    if not np.array_equal(p[-1], pts[-1]):
        p = np.vstack([p, pts[-1]])
    a, b = p[:-1], p[1:]
    n = len(a)
    for i0 in range(0, n, 256):
        i = np.arange(i0, min(n, i0 + 256))[:, None]
        j = np.arange(n)[None, :]
        valid = (j > i + 1) & ~((i == 0) & (j == n - 1))
        hit = valid & _segments_cross(a[i], b[i], a[j], b[j])
        if hit.any():
            ii, jj = np.argwhere(hit)[0]
            x, y = a[i0 + ii]
            raise TrajectoryError(
                f"{curve.where}: the closed curve crosses itself near x={x:.4g}, y={y:.4g} m"
            )


def _segments_cross(p1: F64, p2: F64, q1: F64, q2: F64) -> NDArray[np.bool_]:
    def orient(a: F64, b: F64, c: F64) -> F64:
        return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (
            c[..., 0] - a[..., 0]
        )

    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    return (d1 * d2 < 0) & (d3 * d4 < 0)


def _nearest_on_polyline(poly: F64, p: F64) -> F64:
    """Nearest points on a polyline (M, 2) to query points (N, 2), in memory-bounded chunks."""
    return _polyline_foot(poly, p)[0]


def _polyline_foot(poly: F64, p: F64) -> tuple[F64, F64]:
    """Nearest points on a polyline (M, 2) to points (N, 2) and their arc length along it [m]."""
    ax, ay = poly[:-1, 0], poly[:-1, 1]
    abx, aby = poly[1:, 0] - ax, poly[1:, 1] - ay
    ab2 = np.maximum(abx * abx + aby * aby, 1e-300)
    cum = np.concatenate([[0.0], np.cumsum(np.sqrt(abx * abx + aby * aby))])
    out = np.empty_like(p)
    arc = np.empty(len(p))
    chunk = max(1, 2_000_000 // max(len(ax), 1))
    for s in range(0, len(p), chunk):
        qx, qy = p[s : s + chunk, 0:1], p[s : s + chunk, 1:2]
        t = np.clip(((qx - ax) * abx + (qy - ay) * aby) / ab2, 0.0, 1.0)
        dx = qx - ax - t * abx
        dy = qy - ay - t * aby
        k = np.argmin(dx * dx + dy * dy, axis=1)
        tk = t[np.arange(len(k)), k]
        out[s : s + chunk, 0] = ax[k] + tk * abx[k]
        out[s : s + chunk, 1] = ay[k] + tk * aby[k]
        arc[s : s + chunk] = cum[k] + tk * (cum[k + 1] - cum[k])
    return out, arc
