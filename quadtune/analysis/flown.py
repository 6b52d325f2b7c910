"""The flown part of a flight: tracking modes, transient and steady parts, laps, the guarantee.

Definitions (docs/commands/analyze.md, "The flown part", gives them for users):

- **Tracking modes** are every ``nav_state`` except take-off, landing and return
  (:data:`NOT_TRACKING`) and the modes without a position setpoint (MANUAL, STAB, ACRO).
- **With a config**, the *tracking interval* is the tracked part's kept samples in tracking
  modes (:mod:`quadtune.analysis.tracked`: where the reference runs along the curve); without
  a tracked part, the tracking-mode interval holding the most kept samples within
  :data:`PICK_BAND_M` of the curve among those with :data:`PICK_MIN_SHARE` of the largest
  one's samples. The *steady* part starts at the first kept sample of that interval from which
  every kept sample for ``hold_s`` is inside the band (|cross-track| <= ``band_xy_m`` and
  |altitude error| <= ``band_z_m``), and runs to the interval's end; the *transient* part is
  the interval before it.
- **Laps** (closed curves): the tracking interval split where the distance travelled along the
  curve (:func:`quadtune.core.metrics.lap_progress_m`) crosses a multiple of the curve length:
  the setpoint's from the tracked part's start (the commanded laps) with the ``setpoint``
  source, else the vehicle's from its first kept sample; a lap is steady when it starts inside
  the steady part.
- **Stretches**: the tracked part's parts of one reference, each with its errors, the speed
  error against its own v_ref.
- **Guarantee**: the closed forms of F, Z, V (docs/control-law.md section 5) from the
  deviations at the tracking interval's first kept sample, with the config's gains, against the
  measured ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadtune.analysis.tracked import Stretch, Tracked
from quadtune.core import transient
from quadtune.core.metrics import TrackingErrors, lap_progress_m
from quadtune.core.movement import MovementField
from quadtune.core.params import Scenario
from quadtune.core.trajectory import Curve

__all__ = [
    "NOT_TRACKING",
    "FlownOptions",
    "TrackingStats",
    "Part",
    "Lap",
    "Guarantee",
    "Direction",
    "Flown",
    "StretchPart",
    "tracking_stats",
    "tracking_mask",
    "flown_part",
]

#: Modes that are take-off, landing or return, or have no position setpoint: never tracking.
NOT_TRACKING = frozenset(
    {
        "AUTO_TAKEOFF",
        "AUTO_VTOL_TAKEOFF",
        "AUTO_LAND",
        "AUTO_PRECLAND",
        "AUTO_RTL",
        "DESCEND",
        "TERMINATION",
        "MANUAL",
        "STAB",
        "ACRO",
    }
)


#: The tracking interval is picked by its samples within this distance of the reference [m] ...
PICK_BAND_M = 0.25
#: ... among the intervals with at least this share of the largest one's kept samples.
PICK_MIN_SHARE = 0.25
#: The automatic band: this many times the RMS error of the interval's second half ...
AUTO_BAND_FACTOR = 3.0
#: ... at least this [m] ...
AUTO_BAND_FLOOR_M = 0.01
#: ... and at most this [m]: a vehicle further off than that is not following the curve.
AUTO_BAND_MAX_M = 0.1


@dataclass(frozen=True)
class FlownOptions:
    """The band around the reference [m] (None: automatic, per axis) and how long the vehicle
    must stay in it [s]."""

    band_m: float | None = None
    hold_s: float = 3.0


@dataclass(frozen=True)
class TrackingStats:
    """RMS and max of the position errors over kept samples [m, m/s]; NaN without samples.

    PX4 reference: axes x, y, z (north, east, down). Config reference: x is the signed
    cross-track distance (RMS and max of its magnitude, ``mean_xy_m`` its signed mean), y unused
    (NaN), z the altitude error, plus the speed error.
    """

    n_samples: int
    rms_xy_m: float
    rms_z_m: float
    max_xy_m: float
    max_z_m: float
    rms_axis_m: tuple[float, float, float]
    max_axis_m: tuple[float, float, float]
    rms_speed_m_s: float = math.nan
    max_speed_m_s: float = math.nan
    mean_xy_m: float = math.nan


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def _max_abs(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if x.size else math.nan


def interpolate_setpoint(t_sp_s: np.ndarray, sp: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """Linear interpolation of an (M, k) setpoint at times ``t_s``; NaN outside its range."""
    out = np.full((np.size(t_s), sp.shape[1]), np.nan)
    if t_sp_s.size == 0:
        return out
    for k in range(sp.shape[1]):
        out[:, k] = np.interp(t_s, t_sp_s, sp[:, k], left=np.nan, right=np.nan)
    return out


def tracking_stats(err: np.ndarray, speed: np.ndarray | None, sel: np.ndarray) -> TrackingStats:
    """Stats of (N, 3) axis errors over ``sel``; with ``speed`` (config) column 0 is the signed
    cross-track distance and column 1 unused."""
    e = err[sel]
    xy = e[:, 0] if speed is not None else np.hypot(e[:, 0], e[:, 1])
    sp = speed[sel] if speed is not None else np.zeros(0)
    config = speed is not None
    return TrackingStats(
        n_samples=int(e.shape[0]),
        rms_xy_m=_rms(xy),
        rms_z_m=_rms(e[:, 2]),
        max_xy_m=_max_abs(xy),
        max_z_m=_max_abs(e[:, 2]),
        rms_axis_m=tuple(_rms(e[:, k]) for k in range(3)),  # type: ignore[arg-type]
        max_axis_m=tuple(_max_abs(e[:, k]) for k in range(3)),  # type: ignore[arg-type]
        rms_speed_m_s=_rms(sp) if config else math.nan,
        max_speed_m_s=_max_abs(sp) if config else math.nan,
        mean_xy_m=float(np.mean(xy)) if config and xy.size else math.nan,
    )


@dataclass(frozen=True)
class Part:
    """A time part of the flight [s] and the errors over its kept samples."""

    name: str
    t0_s: float
    t1_s: float
    tracking: TrackingStats


@dataclass(frozen=True)
class Lap:
    """One lap of a closed curve: its time span [s] and errors [m, m/s]."""

    index: int
    t0_s: float
    t1_s: float
    complete: bool
    steady: bool
    tracking: TrackingStats


@dataclass(frozen=True)
class Guarantee:
    """Measured against guaranteed transient of F, Z, V from the tracking start.

    ``x0``/``xdot0``: the deviations and their rates at ``t0_s`` (f units, m, m/s; per s);
    settle times are seconds after ``t0_s`` (inf = never); ``gap_max`` is the largest
    |measured - closed form| over the tracking interval.
    """

    t0_s: float
    x0: dict[str, float]
    xdot0: dict[str, float]
    settle_s: dict[str, float]
    settle_guaranteed_s: dict[str, float]
    gap_max: dict[str, float]


@dataclass(frozen=True)
class Direction:
    """The direction flown against the configured one."""

    configured: str
    flown: str  # "as_configured", "reversed" or "undetermined"
    progress_m: float
    rms_speed_flown_m_s: float
    message: str | None


@dataclass(frozen=True)
class StretchPart:
    """A stretch of the tracked part and its errors (speed error against its own v_ref)."""

    stretch: Stretch
    tracking: TrackingStats


@dataclass(frozen=True)
class Flown:
    """The tracking interval and its parts (config reference); ``tracked`` is where the
    reference ran along the curve (None: the interval is a mode's, as a fallback)."""

    mode: str
    interval_s: tuple[float, float]
    options: FlownOptions
    band_m: tuple[float, float]
    transient: Part | None
    steady: Part | None
    band_exits: int
    laps: tuple[Lap, ...]
    curve_length_m: float
    guarantee: Guarantee | None
    direction: Direction
    tracked: Tracked | None = None
    stretches: tuple[StretchPart, ...] = ()


def tracking_mask(
    t_s: np.ndarray, modes: list[tuple[str, float, float]], last_closed: bool
) -> np.ndarray:
    """True at times inside a tracking-mode interval ``(mode, t0, t1)`` (``[t0, t1)``, the last
    one closed when ``last_closed``)."""
    mask = np.zeros(t_s.shape, bool)
    for k, (mode, t0, t1) in enumerate(modes):
        if mode in NOT_TRACKING:
            continue
        end = (t_s <= t1) if last_closed and k == len(modes) - 1 else (t_s < t1)
        mask |= (t_s >= t0) & end
    return mask


def _in_band(err: np.ndarray, band_xy_m: float, band_z_m: float) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return (np.abs(err[:, 0]) <= band_xy_m) & (np.abs(err[:, 2]) <= band_z_m)


def _bands(err: np.ndarray, sel: np.ndarray, opts: FlownOptions) -> tuple[float, float]:
    """(cross-track, altitude) band [m]: ``--band``, or AUTO_BAND_FACTOR x the RMS of each error
    over the second half (in samples) of the interval's kept samples, clipped to
    [AUTO_BAND_FLOOR_M, AUTO_BAND_MAX_M]."""
    if opts.band_m is not None:
        return opts.band_m, opts.band_m
    idx = np.flatnonzero(sel)
    late = idx[idx.size // 2 :]
    xy, z = (
        min(AUTO_BAND_MAX_M, max(AUTO_BAND_FLOOR_M, AUTO_BAND_FACTOR * _rms(err[late, k])))
        for k in (0, 2)
    )
    return xy, z


def _pick_interval(
    t_s: np.ndarray, kept: np.ndarray, band: np.ndarray, modes: list[tuple[str, float, float]]
) -> tuple[str, float, float, np.ndarray] | None:
    """The tracking-mode interval with the most kept in-band samples among those holding at
    least PICK_MIN_SHARE of the largest one's kept samples (a short hold beside a long, poorly
    tracked flight is not picked), and its kept mask."""
    found = []
    for k, (mode, t0, t1) in enumerate(modes):
        if mode in NOT_TRACKING:
            continue
        end = (t_s <= t1) if k == len(modes) - 1 else (t_s < t1)
        sel = kept & (t_s >= t0) & end
        if sel.any():
            found.append((int(np.count_nonzero(sel)), int(np.count_nonzero(sel & band)), k))
    if not found:
        return None
    largest = max(n for n, _, _ in found)
    _, _, k = max((f for f in found if f[0] >= PICK_MIN_SHARE * largest), key=lambda f: f[1])
    mode, t0, t1 = modes[k]
    end = (t_s <= t1) if k == len(modes) - 1 else (t_s < t1)
    return mode, t0, t1, kept & (t_s >= t0) & end


def _steady_start(t_s: np.ndarray, sel: np.ndarray, band: np.ndarray, hold_s: float) -> int | None:
    """Index of the first kept sample from which every kept sample for ``hold_s`` is in band."""
    idx = np.flatnonzero(sel)
    tt, ok = t_s[idx], band[idx]
    bad = np.flatnonzero(~ok)
    starts = np.flatnonzero(ok & ~np.concatenate([[False], ok[:-1]]))
    for j in starts:
        k = int(np.searchsorted(bad, j))
        end_t = tt[bad[k]] if k < bad.size else tt[-1]
        if end_t - tt[j] >= hold_s:
            return int(idx[j])
    return None


#: A lap is complete when it covers at least this fraction of the curve length.
LAP_COMPLETE_FRACTION = 0.95
#: Progress past the last lap boundary shorter than this fraction of the length joins that lap.
LAP_TAIL_FRACTION = 0.05


def _laps(
    t_s: np.ndarray,
    idx: np.ndarray,
    progress: np.ndarray,
    length_m: float,
    err: np.ndarray,
    speed: np.ndarray,
    steady_t0_s: float,
) -> tuple[Lap, ...]:
    """Split the samples ``idx`` (progress from the first) by lap number floor(progress / L)."""
    if not idx.size or length_m <= 0:
        return ()
    reach = np.maximum.accumulate(progress)  # jitter back over a boundary stays in its lap
    last = max(0, int(np.floor((reach[-1] - LAP_TAIL_FRACTION * length_m) / length_m)))
    lap_no = np.minimum(np.floor(reach / length_m).astype(int), last)
    laps = []
    for k in range(max(0, int(lap_no.min())), int(lap_no.max()) + 1):
        mine = idx[lap_no == k]
        if not mine.size:
            continue
        nxt = idx[lap_no > k]
        t1 = float(t_s[nxt[0]]) if nxt.size else float(t_s[mine[-1]])
        covered = float(reach[lap_no == k].max()) - k * length_m
        complete = bool(nxt.size) or covered >= LAP_COMPLETE_FRACTION * length_m
        m = np.zeros(t_s.shape, bool)
        m[mine] = True
        t0 = float(t_s[mine[0]])
        steady = t0 >= steady_t0_s
        laps.append(Lap(k + 1, t0, t1, complete, steady, tracking_stats(err, speed, m)))
    return tuple(laps)


def _direction(
    configured: str, progress_m: float, length_m: float, closed: bool, speed_flown: np.ndarray
) -> Direction:
    """Reversed when the net progress is negative by over 10 % of a closed curve or 1 m."""
    threshold = 0.1 * length_m if closed else 1.0
    if progress_m > threshold:
        return Direction(configured, "as_configured", progress_m, _rms(speed_flown), None)
    if progress_m < -threshold:
        other = "cw" if configured == "ccw" else "ccw"
        msg = (
            f"the vehicle flew the curve against the config's direction ({configured});"
            f" set movement.direction: {other} (or --set movement.direction={other}) to analyse"
            " the flight as flown"
        )
        return Direction(configured, "reversed", progress_m, _rms(speed_flown), msg)
    return Direction(configured, "undetermined", progress_m, math.nan, None)


def _guarantee(
    t_s: np.ndarray,
    sel: np.ndarray,
    pos: np.ndarray,
    vel: np.ndarray,
    te: TrackingErrors,
    curve: Curve,
    cfg: Scenario,
) -> Guarantee | None:
    """Closed forms from the first kept sample of ``sel`` against the measured deviations."""
    idx = np.flatnonzero(sel)
    if idx.size < 2:
        return None
    i0 = int(idx[0])
    g = cfg.gains
    f, fx, fy = curve.eval_s(float(pos[i0, 0]), float(pos[i0, 1]))[:3]
    x0 = {"F": float(f), "Z": float(te.alt_err_m[i0]), "V": float(te.speed_err_m_s[i0])}
    xdot0 = {"F": float(fx * vel[i0, 0] + fy * vel[i0, 1]), "Z": float(-vel[i0, 2])}
    tt = t_s[idx] - t_s[i0]
    measured = {
        "t_s": tt,
        "F": curve.value(pos[idx, 0], pos[idx, 1]),
        "Z": te.alt_err_m[idx],
        "V": te.speed_err_m_s[idx],
    }

    def closed(t: np.ndarray) -> dict[str, np.ndarray]:
        return {
            "t_s": t,
            "F": transient.second_order(t, x0["F"], xdot0["F"], g.k_f, g.alpha_f),
            "Z": transient.second_order(t, x0["Z"], xdot0["Z"], g.k_z, g.alpha_z),
            "V": transient.first_order(t, x0["V"], g.alpha_v),
        }

    fine = np.linspace(0.0, float(tt[-1]), int(float(tt[-1]) * 1000) + 1)
    cf = closed(tt)
    gap = {k: float(np.max(np.abs(measured[k] - cf[k]))) for k in "FZV"}
    return Guarantee(
        t0_s=float(t_s[i0]),
        x0=x0,
        xdot0=xdot0,
        settle_s=transient.settle_times(measured),
        settle_guaranteed_s=transient.settle_times(closed(fine)),
        gap_max=gap,
    )


def _count_exits(band: np.ndarray, sel: np.ndarray) -> int:
    """Number of in-band to out-of-band transitions among the samples ``sel``."""
    b = band[sel]
    return int(np.count_nonzero(b[:-1] & ~b[1:])) if b.size > 1 else 0


def flown_part(
    t_s: np.ndarray,
    pos_ned_m: np.ndarray,
    vel_ned_m_s: np.ndarray,
    err: np.ndarray,
    te: TrackingErrors,
    kept: np.ndarray,
    modes: list[tuple[str, float, float]],
    curve: Curve,
    cfg: Scenario,
    opts: FlownOptions,
    tracked: Tracked | None = None,
) -> Flown | None:
    """The tracking interval, its transient and steady parts, laps, guarantee and direction.

    The interval is the ``tracked`` part's kept samples in tracking modes; without one, the
    tracking-mode interval with the most samples near the curve.

    ``err`` is (N, 3): signed cross-track, unused, altitude error; ``te`` the config errors;
    ``modes`` the ``(mode, t0, t1)`` intervals (no modes logged: one interval over the log).
    None when no kept sample lies in a tracking mode.
    """
    if not modes:
        modes = [
            ("UNKNOWN", float(t_s[0]) if t_s.size else 0.0, float(t_s[-1]) if t_s.size else 0.0)
        ]
    picked = _tracked_interval(t_s, kept, modes, tracked)
    if picked is None:
        tracked = None
        picked = _pick_interval(t_s, kept, _in_band(err, PICK_BAND_M, PICK_BAND_M), modes)
    if picked is None:
        return None
    mode, t0, t1, sel = picked
    bands = _bands(err, sel, opts)
    band = _in_band(err, *bands)
    speed = te.speed_err_m_s
    closed_curve = curve.closed
    sign = curve.trace_sign(cfg.movement.direction)
    arc = curve.arc_position_m(pos_ned_m[sel, :2])
    prog_all = lap_progress_m(arc, curve.length_m, closed_curve, sign)
    _, v_ref = MovementField(cfg.movement).refs(pos_ned_m[:, 0], pos_ned_m[:, 1])
    speed_flown = -(speed + v_ref) - v_ref  # tangential speed the other way round, minus v_ref
    commanded = tracked is not None and tracked.source == "setpoint"
    net = None
    if tracked is not None and commanded and tracked.progress_m.size:
        net = float(tracked.progress_m[-1])
    direction = _direction(
        cfg.movement.direction, float(prog_all[-1]) if net is None else net, curve.length_m,
        closed_curve, speed_flown[sel],
    )  # fmt: skip
    i_steady = _steady_start(t_s, sel, band, opts.hold_s)
    idx = np.flatnonzero(sel)
    t_last = float(t_s[idx[-1]])
    ts0 = math.inf if i_steady is None else float(t_s[i_steady])
    t_first = float(t_s[idx[0]])
    tr = Part("transient", t_first, min(ts0, t_last), tracking_stats(err, speed, sel & (t_s < ts0)))
    steady = None
    if i_steady is not None:
        steady = Part("steady", ts0, t_last, tracking_stats(err, speed, sel & (t_s >= ts0)))
    exits = _count_exits(band, sel & (t_s >= ts0))
    laps: tuple[Lap, ...] = ()
    if closed_curve:
        p = prog_all
        if commanded and tracked is not None and tracked.progress_t_s.size:
            p = np.interp(t_s[idx], tracked.progress_t_s, tracked.progress_m)
        p = -p if direction.flown == "reversed" else p
        laps = _laps(t_s, idx, p, curve.length_m, err, speed, ts0)
    stretches: tuple[StretchPart, ...] = ()
    if tracked is not None:
        stretches = _stretch_parts(tracked, t_s, sel, err, speed + v_ref)
    return Flown(
        mode=mode,
        interval_s=(t0, t1),
        options=opts,
        band_m=bands,
        transient=tr,
        steady=steady,
        band_exits=exits,
        laps=laps,
        curve_length_m=curve.length_m,
        guarantee=_guarantee(t_s, sel, pos_ned_m, vel_ned_m_s, te, curve, cfg),
        direction=direction,
        tracked=tracked,
        stretches=stretches,
    )


def _tracked_interval(
    t_s: np.ndarray,
    kept: np.ndarray,
    modes: list[tuple[str, float, float]],
    tracked: Tracked | None,
) -> tuple[str, float, float, np.ndarray] | None:
    """The tracked part's kept samples in tracking modes, named by the mode most of them are
    in; None without a tracked part or samples in it."""
    if tracked is None:
        return None
    inside = (t_s >= tracked.t0_s) & (t_s <= tracked.t1_s)
    sel = kept & inside & tracking_mask(t_s, modes, True)
    if not sel.any():
        return None
    counts: dict[str, int] = {}
    for k, (mode, m0, m1) in enumerate(modes):
        end = (t_s <= m1) if k == len(modes) - 1 else (t_s < m1)
        counts[mode] = counts.get(mode, 0) + int(np.count_nonzero(sel & (t_s >= m0) & end))
    mode = max(counts, key=lambda m: counts[m])
    return mode, tracked.t0_s, tracked.t1_s, sel


def _stretch_parts(
    tracked: Tracked,
    t_s: np.ndarray,
    sel: np.ndarray,
    err: np.ndarray,
    tangential_m_s: np.ndarray,
) -> tuple[StretchPart, ...]:
    """Each stretch's errors; its speed error is the tangential speed - its own v_ref."""
    out = []
    last = len(tracked.stretches) - 1
    for k, s in enumerate(tracked.stretches):
        end = (t_s <= s.t1_s) if k == last else (t_s < s.t1_s)
        m = sel & (t_s >= s.t0_s) & end
        out.append(StretchPart(s, tracking_stats(err, tangential_m_s - s.v_ref_m_s, m)))
    return tuple(out)
