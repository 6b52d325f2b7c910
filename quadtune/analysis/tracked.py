"""The tracked part of a flight: where the reference runs along the curve, and its stretches.

The tracked part is taken from the first source that has one (docs/commands/analyze.md, "The
flown part"):

- ``fly_events``: ``fly``'s own ``trajectory_law.engaged`` (a log ``fly`` wrote);
- ``setpoint``: PX4's position setpoint within :data:`SETPOINT_ON_CURVE_M` of the curve and
  progressing along it at :data:`SPEED_RANGE` times the config's v_ref (take-off, transit and
  holds do not progress along the curve);
- ``on_curve``: the vehicle itself within :data:`ON_CURVE_M` of the curve, progressing along it
  at that speed over :data:`SPEED_WINDOW_S`.

Runs separated by less than :data:`GAP_S` are one run; the longest run (at least
:data:`MIN_RUN_S`) is the tracked part. Its **stretches** are the parts with one reference: a new
stretch starts where the reference speed (``fly``'s v_ref, or the setpoint's speed along the
curve, median over :data:`SPEED_WINDOW_S`) moves more than :data:`STRETCH_SPEED_CHANGE` from the
stretch's own, or where a parameter changes (``upload --component 191`` during ``fly``, or PX4's
changed parameters).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from quadtune.core.metrics import lap_progress_m
from quadtune.core.trajectory import Curve

#: The config's v_ref [m/s] at (N, 2) north-east positions.
VRefAt = Callable[[np.ndarray], np.ndarray]

__all__ = [
    "SETPOINT_ON_CURVE_M",
    "ON_CURVE_M",
    "SPEED_RANGE",
    "Stretch",
    "Tracked",
    "find_tracked",
    "moving_setpoint",
    "runs_of",
]

#: A setpoint this close to the curve is on it [m].
SETPOINT_ON_CURVE_M = 0.1
#: The vehicle this close to the curve is on it (the ``on_curve`` source) [m].
ON_CURVE_M = 0.25
#: Progress along the curve counts at these multiples of v_ref (low, high): a hold or a transit
#: across the curve does not progress along it; a flight faster than its config still does.
SPEED_RANGE = (0.25, 10.0)
#: Speeds are medians over this window [s].
SPEED_WINDOW_S = 1.0
#: Runs closer than this are one run [s].
GAP_S = 1.0
#: A tracked part lasts at least this [s].
MIN_RUN_S = 2.0
#: Without a curve, the setpoint moves when its horizontal speed is at least this [m/s].
MIN_MOVING_M_S = 0.05
#: A stretch ends where the reference speed leaves its own by this fraction, for SPEED_WINDOW_S.
STRETCH_SPEED_CHANGE = 0.15


@dataclass(frozen=True)
class Stretch:
    """A part of the tracked part with one reference: its speed [m/s] and the parameters that
    change in flight, at their values in this stretch (name -> value)."""

    index: int
    t0_s: float
    t1_s: float
    v_ref_m_s: float
    parameters: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Tracked:
    """The tracked part [s], where it was found, its stretches and the reference's progress
    along the curve (``progress_t_s``, ``progress_m``: from the part's start, + along travel)."""

    source: str
    t0_s: float
    t1_s: float
    stretches: tuple[Stretch, ...]
    progress_t_s: np.ndarray
    progress_m: np.ndarray


def runs_of(t_s: np.ndarray, mask: np.ndarray, gap_s: float) -> list[tuple[int, int]]:
    """Index ranges ``[i0, i1]`` (inclusive) of the True runs of ``mask``, runs whose ends are
    less than ``gap_s`` apart joined."""
    idx = np.flatnonzero(mask)
    if not idx.size:
        return []
    out: list[tuple[int, int]] = []
    i0 = prev = int(idx[0])
    for i in idx[1:].tolist():
        if i != prev + 1 and t_s[i] - t_s[prev] >= gap_s:
            out.append((i0, prev))
            i0 = i
        prev = i
    out.append((i0, prev))
    return out


def _longest(t_s: np.ndarray, mask: np.ndarray) -> tuple[int, int] | None:
    best = max(runs_of(t_s, mask, GAP_S), key=lambda r: t_s[r[1]] - t_s[r[0]], default=None)
    if best is None or t_s[best[1]] - t_s[best[0]] < MIN_RUN_S:
        return None
    return best


def _rolling_median_speed(t_s: np.ndarray, progress_m: np.ndarray) -> np.ndarray:
    """Speed along the curve [m/s] at each sample: the median, over SPEED_WINDOW_S around it,
    of the speeds between successive *distinct* values (a setpoint logged twice as often as it
    is sent repeats each value; those repeats are not stops). NaN with fewer than two."""
    n = t_s.size
    if n < 2:
        return np.full(n, np.nan)
    distinct = np.concatenate([[True], np.diff(progress_m) != 0])
    td, pd = t_s[distinct], progress_m[distinct]
    if td.size < 2:
        return np.zeros(n)
    dt = np.diff(td)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.where(dt > 0, np.diff(pd) / dt, np.nan)
    tm = 0.5 * (td[1:] + td[:-1])
    lo = np.searchsorted(tm, t_s - SPEED_WINDOW_S / 2, side="left")
    hi = np.searchsorted(tm, t_s + SPEED_WINDOW_S / 2, side="right")
    out = np.full(n, np.nan)
    for k in range(n):
        w = v[lo[k] : max(hi[k], lo[k] + 1)] if lo[k] < v.size else v[-1:]
        w = w[np.isfinite(w)]
        if w.size:
            out[k] = float(np.median(w))
    return out


def _progress(curve: Curve, xy: np.ndarray, sign: float) -> np.ndarray:
    arc = curve.arc_position_m(xy)
    return lap_progress_m(arc, curve.length_m, curve.closed, sign)


def _moving(speed: np.ndarray, v_ref: np.ndarray) -> np.ndarray:
    """Progressing along the curve at SPEED_RANGE times v_ref, either way round (a reference
    run against the config's direction is still the trajectory; ``direction`` says so)."""
    with np.errstate(invalid="ignore"):
        v = np.abs(speed)
        return (v >= SPEED_RANGE[0] * v_ref) & (v <= SPEED_RANGE[1] * v_ref)


def _from_events(
    engaged: tuple[np.ndarray, np.ndarray] | None,
) -> tuple[float, float] | None:
    if engaged is None:
        return None
    t, on = engaged
    run = _longest(t, np.asarray(on) > 0)
    return None if run is None else (float(t[run[0]]), float(t[run[1]]))


def _from_setpoint(
    setpoint: tuple[np.ndarray, np.ndarray] | None, curve: Curve, sign: float, v_ref: VRefAt
) -> tuple[float, float] | None:
    """The longest run of setpoints on the curve progressing at about v_ref."""
    if setpoint is None:
        return None
    t, sp = setpoint
    ok = np.isfinite(sp[:, :2]).all(axis=1)
    t, xy = t[ok], sp[ok, :2]
    if t.size < 3:
        return None
    progress = _progress(curve, xy, sign)
    speed = _rolling_median_speed(t, progress)
    on = curve.distance_m(xy) <= SETPOINT_ON_CURVE_M
    run = _longest(t, on & _moving(speed, v_ref(xy)))
    if run is None:
        return None
    i0, i1 = _motion_edges(np.abs(np.diff(progress)) > _STILL_M, *run)
    # the first setpoint that has moved; the first of all when it never stood still
    return float(t[i0 + 1 if i0 > 0 else 0]), float(t[i1])


#: A setpoint step along the curve of no more than this is the reference standing still [m]
#: (a held setpoint repeats the same float32 position exactly).
_STILL_M = 0.0


def _motion_edges(step: np.ndarray, i0: int, i1: int) -> tuple[int, int]:
    """A run's ends moved onto where the reference starts and stops moving: the sample its
    first step along the curve leaves and the sample its last step reaches (``step[k]``: it
    moved from sample k to k + 1)."""
    while i0 > 0 and step[i0 - 1]:
        i0 -= 1
    while i0 < i1 and not step[i0]:
        i0 += 1
    while i1 < step.size and step[i1]:
        i1 += 1
    while i1 > i0 and not step[i1 - 1]:
        i1 -= 1
    return i0, i1


def moving_setpoint(t_s: np.ndarray, sp_ned_m: np.ndarray) -> tuple[float, float] | None:
    """Without a curve: the longest run (MIN_RUN_S, gaps under GAP_S joined) of the setpoint
    moving horizontally at MIN_MOVING_M_S or more (median over SPEED_WINDOW_S), from its first
    moved sample to its last; take-off and landing (vertical) and holds (still) are not in it."""
    ok = np.isfinite(sp_ned_m[:, :2]).all(axis=1)
    t, xy = t_s[ok], sp_ned_m[ok, :2]
    if t.size < 3:
        return None
    travelled = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    speed = _rolling_median_speed(t, travelled)
    with np.errstate(invalid="ignore"):
        run = _longest(t, speed >= MIN_MOVING_M_S)
    if run is None:
        return None
    i0, i1 = _motion_edges(np.diff(travelled) > _STILL_M, *run)
    return float(t[i0 + 1 if i0 > 0 else 0]), float(t[i1])


def _from_position(
    t_s: np.ndarray, pos: np.ndarray, kept: np.ndarray, curve: Curve, sign: float, v_ref: VRefAt
) -> tuple[float, float] | None:
    idx = np.flatnonzero(kept)
    if idx.size < 3:
        return None
    t, xy = t_s[idx], pos[idx, :2]
    speed = _rolling_median_speed(t, _progress(curve, xy, sign))
    on = curve.distance_m(xy) <= ON_CURVE_M
    run = _longest(t, on & _moving(speed, v_ref(xy)))
    return None if run is None else (float(t[run[0]]), float(t[run[1]]))


def _speed_breaks(t_s: np.ndarray, speed: np.ndarray, t0: float, t1: float) -> list[float]:
    """Times in (t0, t1) where the reference speed leaves the current stretch's speed."""
    inside = (t_s >= t0) & (t_s <= t1) & np.isfinite(speed)
    t, v = t_s[inside], speed[inside]
    out: list[float] = []
    k0 = 0
    while k0 < t.size:
        ref = float(np.median(v[k0 : np.searchsorted(t, t[k0] + SPEED_WINDOW_S) + 1]))
        off = np.abs(v - ref) > STRETCH_SPEED_CHANGE * max(abs(ref), 1e-6)
        off[: k0 + 1] = False
        nxt = None
        for k in np.flatnonzero(off):
            end = np.searchsorted(t, t[k] + SPEED_WINDOW_S / 2)
            if end < t.size and off[k:end].all():
                nxt = int(k)
                break
        if nxt is None:
            break
        # the median over a centred window turns where the step is
        out.append(float(t[nxt]))
        k0 = int(np.searchsorted(t, t[nxt] + SPEED_WINDOW_S / 2))
    return out


def _stretches(
    t0: float,
    t1: float,
    speed_t_s: np.ndarray,
    speed_m_s: np.ndarray,
    changes: Sequence[tuple[float, str, float]],
    v_ref_cfg: float,
    initial: Mapping[str, float],
) -> tuple[Stretch, ...]:
    breaks = {t for t, _, _ in changes if t0 < t < t1}
    last = t0
    for t in _speed_breaks(speed_t_s, speed_m_s, t0, t1):
        # a speed "stretch" shorter than MIN_RUN_S is the reference ramping, not a stretch
        if t - last >= MIN_RUN_S and t1 - t >= MIN_RUN_S:
            breaks.add(t)
            last = t
    edges = [t0, *sorted(breaks), t1]
    out = []
    for k in range(len(edges) - 1):
        a, b = edges[k], edges[k + 1]
        sel = (speed_t_s >= a) & (speed_t_s < b) & np.isfinite(speed_m_s)
        v = float(np.median(speed_m_s[sel])) if sel.any() else v_ref_cfg
        out.append(Stretch(k + 1, a, b, v, _in_effect(a, t1, changes, initial)))
    return tuple(out)


def _in_effect(
    t_s: float,
    t_end_s: float,
    changes: Sequence[tuple[float, str, float]],
    initial: Mapping[str, float],
) -> dict[str, float]:
    """The parameters changed by ``t_end_s``, at their values in effect at ``t_s`` (the log's
    initial value before their first change)."""
    names = sorted({name for t, name, _ in changes if t <= t_end_s})
    out = {n: float(initial[n]) for n in names if n in initial}
    for t, name, value in changes:
        if t <= t_s + 1e-9:
            out[name] = value
    return {n: out[n] for n in names if n in out}


def find_tracked(
    t_s: np.ndarray,
    pos_ned_m: np.ndarray,
    kept: np.ndarray,
    curve: Curve,
    sign: float,
    v_ref_at: VRefAt,
    setpoint: tuple[np.ndarray, np.ndarray] | None,
    engaged: tuple[np.ndarray, np.ndarray] | None,
    law_v_ref: tuple[np.ndarray, np.ndarray] | None,
    changes: Sequence[tuple[float, str, float]] = (),
    initial: Mapping[str, float] | None = None,
) -> Tracked | None:
    """The tracked part (module docstring); None when no source finds one.

    ``v_ref_at(xy)`` is the config's v_ref at (N, 2) positions; ``setpoint`` and ``engaged``,
    ``law_v_ref`` are (t_s, values) pairs; ``changes`` the parameter changes (t_s, name, value)
    and ``initial`` the log's parameters before them.
    """
    finders = (
        ("fly_events", lambda: _from_events(engaged)),
        ("setpoint", lambda: _from_setpoint(setpoint, curve, sign, v_ref_at)),
        ("on_curve", lambda: _from_position(t_s, pos_ned_m, kept, curve, sign, v_ref_at)),
    )
    found = next(((name, sp) for name, fn in finders if (sp := fn()) is not None), None)
    if found is None:
        return None
    source, span = found
    t0, t1 = span
    pt, pm = _reference_progress(source, t_s, pos_ned_m, kept, curve, sign, setpoint, t0, t1)
    if source == "fly_events" and law_v_ref is not None:
        st, sv = law_v_ref
    else:
        st, sv = pt, np.abs(_rolling_median_speed(pt, pm))
    v_cfg = float(np.nanmedian(v_ref_at(pos_ned_m[kept, :2]))) if kept.any() else math.nan
    return Tracked(
        source, t0, t1, _stretches(t0, t1, st, sv, changes, v_cfg, initial or {}), pt, pm
    )


def _reference_progress(
    source: str,
    t_s: np.ndarray,
    pos: np.ndarray,
    kept: np.ndarray,
    curve: Curve,
    sign: float,
    setpoint: tuple[np.ndarray, np.ndarray] | None,
    t0: float,
    t1: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The reference's progress along the curve over [t0, t1] from t0: the setpoint's when it
    is the source, else the vehicle's."""
    if source == "setpoint" and setpoint is not None:
        t, sp = setpoint
        ok = np.isfinite(sp[:, :2]).all(axis=1) & (t >= t0) & (t <= t1)
        return t[ok], _progress(curve, sp[ok, :2], sign)
    sel = kept & (t_s >= t0) & (t_s <= t1)
    return t_s[sel], _progress(curve, pos[sel, :2], sign)
