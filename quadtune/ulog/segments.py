"""Segment a flight: armed, airborne, flight-mode and steady-hover intervals.

States (``arming_state``, ``nav_state``, ``landed``) hold from their message until the next one;
before a state's first message it is unknown and counts as false. Times are seconds since the
log's start timestamp. Hover detection works on the ``vehicle_local_position`` samples and
reports every candidate, kept or rejected, with the reason.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quadtune.core.errors import ConfigError, NoFlightError
from quadtune.ulog.px4_msgs import ARMING_STATE_ARMED, NAV_STATE_NAMES
from quadtune.ulog.reader import FlightLog, Series

__all__ = [
    "Interval",
    "HoverThresholds",
    "HoverCandidate",
    "state_at",
    "runs",
    "armed_intervals",
    "airborne_intervals",
    "mode_intervals",
    "armed_mode_intervals",
    "in_intervals",
    "intersect",
    "flight_mask",
    "require_flight",
    "hover_candidates",
    "window_candidate",
    "in_window",
    "parse_window",
    "nav_state_name",
]


@dataclass(frozen=True)
class Interval:
    """A half-open time interval ``[t0_s, t1_s)`` with an optional label (a mode name)."""

    t0_s: float
    t1_s: float
    label: str = ""

    @property
    def duration_s(self) -> float:
        return self.t1_s - self.t0_s


@dataclass(frozen=True)
class HoverThresholds:
    """Steady-hover criteria, checked at each local-position sample.

    Rate and thrust steadiness are averaged over the time since the previous position sample.
    A criterion that fails for less than ``max_spike_s`` (a spike) does not end a hover.
    """

    max_speed_m_s: float = 0.3
    max_rate_deg_s: float = 20.0
    max_thrust_std: float = 0.03
    thrust_window_s: float = 1.0
    min_duration_s: float = 5.0
    trim_s: float = 1.0
    max_spike_s: float = 0.5

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"hover threshold {name}: expected a number >= 0, got {value}")


@dataclass(frozen=True)
class HoverCandidate:
    """A candidate hover, kept or not, and why; every candidate's times mean the same.

    ``steady_s`` is the steady run as detected; ``[t0_s, t1_s]`` is the window an estimate
    uses: the run less ``trim_s`` at each end (collapsed to the run's midpoint when the run is
    shorter than ``2 trim_s``). ``ended_by`` names what ended the run.
    """

    t0_s: float
    t1_s: float
    kept: bool
    reason: str
    stats: dict[str, float] = field(default_factory=dict)
    steady_s: tuple[float, float] | None = None
    ended_by: str = ""

    @property
    def duration_s(self) -> float:
        """The window's length, s."""
        return self.t1_s - self.t0_s


def nav_state_name(value: int) -> str:
    """PX4's name of a ``nav_state`` value (``NAV_<n>`` for unknown ones)."""
    return NAV_STATE_NAMES.get(int(value), f"NAV_{int(value)}")


def state_at(state: Series | None, t_s: np.ndarray, fill: int = -1) -> np.ndarray:
    """The held state at each time in ``t_s``; ``fill`` before the first message."""
    t_s = np.asarray(t_s, dtype=float)
    if state is None or len(state) == 0:
        return np.full(t_s.shape, fill, dtype=np.int64)
    i = np.searchsorted(state.t_s, t_s, side="right") - 1
    out = np.asarray(state.values, dtype=np.int64)[np.maximum(i, 0)]
    return np.where(i >= 0, out, fill)


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges ``[i0, i1)`` of the consecutive True runs of a boolean array."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(m[1:] != m[:-1])
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def _held(
    state: Series | None, t_end_s: float, pred: Callable[[np.ndarray], np.ndarray]
) -> list[Interval]:
    """Intervals where ``pred(value)`` holds for a held state, the last one until ``t_end_s``."""
    if state is None or len(state) == 0:
        return []
    ok = pred(np.asarray(state.values))
    t = state.t_s
    out = []
    for i0, i1 in runs(ok):
        t1 = t[i1] if i1 < t.size else max(t_end_s, t[-1])
        out.append(Interval(float(t[i0]), float(t1)))
    return out


def armed_intervals(log: FlightLog) -> list[Interval]:
    """Intervals with ``vehicle_status.arming_state == 2`` (armed)."""
    return _held(log.arming_state, log.duration_s, lambda v: v == ARMING_STATE_ARMED)


def airborne_intervals(log: FlightLog) -> list[Interval]:
    """Intervals with ``vehicle_land_detected.landed == 0``."""
    return _held(log.landed, log.duration_s, lambda v: v == 0)


def mode_intervals(log: FlightLog) -> list[Interval]:
    """Consecutive ``nav_state`` intervals, labelled with PX4's mode names."""
    s = log.nav_state
    if s is None or len(s) == 0:
        return []
    v = np.asarray(s.values)
    change = np.flatnonzero(np.concatenate([[True], v[1:] != v[:-1]]))
    out = []
    for k, i in enumerate(change):
        t1 = s.t_s[change[k + 1]] if k + 1 < change.size else max(log.duration_s, s.t_s[-1])
        out.append(Interval(float(s.t_s[i]), float(t1), nav_state_name(v[i])))
    return out


def armed_mode_intervals(log: FlightLog) -> list[Interval]:
    """:func:`mode_intervals` while armed, none of zero length: PX4 keeps publishing a
    ``nav_state`` after disarming (OFFBOARD again after AUTO_LAND), which is not a flight mode
    of the flight. Without ``vehicle_status.arming_state`` the mode intervals as logged."""
    modes = mode_intervals(log)
    if log.arming_state is None:
        return modes
    return [iv for iv in intersect(modes, armed_intervals(log)) if iv.t1_s > iv.t0_s]


def intersect(a: Sequence[Interval], b: Sequence[Interval]) -> list[Interval]:
    """Pairwise intersections of two interval lists (labels from ``a``)."""
    out = []
    for x in a:
        for y in b:
            t0, t1 = max(x.t0_s, y.t0_s), min(x.t1_s, y.t1_s)
            if t1 > t0:
                out.append(Interval(t0, t1, x.label or y.label))
    return sorted(out, key=lambda i: i.t0_s)


def in_intervals(t_s: np.ndarray, intervals: Sequence[Interval]) -> np.ndarray:
    """Boolean mask of the times inside any ``[t0, t1)`` interval."""
    t_s = np.asarray(t_s, dtype=float)
    mask = np.zeros(t_s.shape, bool)
    for iv in intervals:
        mask |= (t_s >= iv.t0_s) & (t_s < iv.t1_s)
    return mask


def flight_mask(log: FlightLog, t_s: np.ndarray) -> np.ndarray:
    """True where the vehicle is armed and airborne (``landed == 0``) at ``t_s``.

    Without ``vehicle_land_detected`` every armed time counts as airborne.
    """
    armed = state_at(log.arming_state, t_s) == ARMING_STATE_ARMED
    if log.landed is None:
        return armed
    return armed & (state_at(log.landed, t_s, fill=1) == 0)


def require_flight(log: FlightLog) -> list[Interval]:
    """Armed-and-airborne intervals; :class:`NoFlightError` when there are none."""
    if log.arming_state is None:
        raise NoFlightError(f"{log.path}: topic 'vehicle_status' is missing; cannot tell armed")
    armed = armed_intervals(log)
    if not armed:
        raise NoFlightError(
            f"{log.path}: never armed (vehicle_status.arming_state never 2) - a bench log?"
        )
    if log.landed is None:
        return armed
    flying = intersect(armed, airborne_intervals(log))
    if not flying:
        raise NoFlightError(
            f"{log.path}: no airborne segment while armed (vehicle_land_detected.landed never 0)"
        )
    return flying


def _interval_mean(series: Series | None, t_s: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Mean of ``values`` (sampled at ``series.t_s``) over each ``(t_s[k-1], t_s[k]]``.

    Where no sample falls in an interval the nearest earlier sample is used; NaN without data.
    """
    if series is None or len(series) == 0:
        return np.full(t_s.shape, np.nan)
    c = np.concatenate([[0.0], np.cumsum(values)])
    hi = np.searchsorted(series.t_s, t_s, side="right")
    lo = np.concatenate([[np.searchsorted(series.t_s, t_s[0] - 0.1)], hi[:-1]]) if t_s.size else hi
    n = hi - lo
    mean = np.where(n > 0, (c[hi] - c[lo]) / np.maximum(n, 1), np.nan)
    last = values[np.clip(hi - 1, 0, values.size - 1)]
    return np.where((n == 0) & (hi > 0), last, mean)


def _rolling_std(series: Series, window_s: float) -> np.ndarray:
    """Centred rolling standard deviation over ``window_s`` on an irregular time base."""
    t, v = series.t_s, np.asarray(series.values, dtype=float)
    v = np.where(np.isfinite(v), v, 0.0)
    c1 = np.concatenate([[0.0], np.cumsum(v)])
    c2 = np.concatenate([[0.0], np.cumsum(v * v)])
    lo = np.searchsorted(t, t - window_s / 2, side="left")
    hi = np.searchsorted(t, t + window_s / 2, side="right")
    n = np.maximum(hi - lo, 1)
    mean = (c1[hi] - c1[lo]) / n
    var = np.maximum((c2[hi] - c2[lo]) / n - mean * mean, 0.0)
    return np.sqrt(var)


@dataclass(frozen=True)
class _HoverSignals:
    t_s: np.ndarray
    flying: np.ndarray
    speed_m_s: np.ndarray
    rate_deg_s: np.ndarray
    thrust_std: np.ndarray
    thrust: np.ndarray


def _hover_signals(log: FlightLog, th: HoverThresholds) -> _HoverSignals:
    """Per local-position sample: flying, speed, mean rate, thrust steadiness."""
    t = log.pos_ned_m.t_s
    vel = log.vel_ned_m_s.values
    aligned = log.vel_ned_m_s.t_s.size == t.size
    speed = np.linalg.norm(vel, axis=1) if aligned else np.full(t.shape, np.nan)
    om = log.omega_frd_rad_s
    rate = np.degrees(np.linalg.norm(om.values, axis=1)) if om is not None else None
    ts = log.thrust_sp_norm
    std = _rolling_std(ts, th.thrust_window_s) if ts is not None else None
    return _HoverSignals(
        t_s=t,
        flying=flight_mask(log, t),
        speed_m_s=np.asarray(speed, dtype=float),
        rate_deg_s=_interval_mean(om, t, rate) if rate is not None else np.full(t.shape, np.nan),
        thrust_std=_interval_mean(ts, t, std) if std is not None else np.full(t.shape, np.nan),
        thrust=_interval_mean(ts, t, ts.values) if ts is not None else np.full(t.shape, np.nan),
    )


def _ok(values: np.ndarray, limit: float) -> np.ndarray:
    """Below the limit; a missing signal (NaN) does not reject."""
    return ~(values >= limit)


#: The debounced criteria: (name, signal field, threshold field, unit).
_CRITERIA = (
    ("speed", "speed_m_s", "max_speed_m_s", "m/s"),
    ("angular rate", "rate_deg_s", "max_rate_deg_s", "deg/s"),
    ("thrust std", "thrust_std", "max_thrust_std", ""),
)
#: A run whose samples fail a criterion (spikes) in more than this fraction of it is rejected.
MAX_SPIKE_FRACTION = 0.1


def _debounce(t_s: np.ndarray, bad: np.ndarray, max_spike_s: float) -> np.ndarray:
    """``bad`` without its spikes: interior runs lasting less than ``max_spike_s``.

    A run lasts from its first failing sample to the next passing one.
    """
    out = bad.copy()
    for i0, i1 in runs(bad):
        if i0 > 0 and i1 < t_s.size and t_s[i1] - t_s[i0] < max_spike_s:
            out[i0:i1] = False
    return out


@dataclass(frozen=True)
class _Steadiness:
    """Per sample: each criterion's failures (raw and debounced) and the steady mask."""

    raw: dict[str, np.ndarray]
    failing: dict[str, np.ndarray]
    steady: np.ndarray


def _steadiness(sig: _HoverSignals, th: HoverThresholds, scale: float = 1.0) -> _Steadiness:
    """The steady mask at ``scale`` times every threshold, spikes debounced."""
    raw, failing = {}, {}
    steady = sig.flying.copy()
    for name, sig_field, th_field, _unit in _CRITERIA:
        raw[name] = ~_ok(getattr(sig, sig_field), scale * getattr(th, th_field))
        failing[name] = _debounce(sig.t_s, raw[name], th.max_spike_s)
        steady &= ~failing[name]
    return _Steadiness(raw, failing, steady)


def _ended_by(
    sig: _HoverSignals, st: _Steadiness, th: HoverThresholds, i1: int, scale: float
) -> str:
    """What ended the steady run whose first non-steady sample is ``i1``."""
    t = sig.t_s
    if i1 >= t.size:
        return "the end of the local-position data"
    if not sig.flying[i1]:
        return f"landing or disarming at {t[i1]:.2f} s"
    parts = []
    for name, _sig, th_field, unit in _CRITERIA:
        bad = st.failing[name]
        if bad[i1]:
            j1 = i1 + int(np.argmin(bad[i1:])) if not bad[i1:].all() else t.size
            dur = (t[j1] if j1 < t.size else t[-1]) - t[i1]
            lim = scale * getattr(th, th_field)
            parts.append(
                f"{name} above {lim:g}{(' ' + unit) if unit else ''} for {dur:.1f} s"
                f" from {t[i1]:.2f} s"
            )
    return " and ".join(parts)


def _window(t0: float, t1: float, trim_s: float) -> tuple[float, float]:
    """The run ``[t0, t1]`` less ``trim_s`` at each end, or its midpoint when that is empty."""
    if t1 - t0 < 2 * trim_s:
        mid = 0.5 * (t0 + t1)
        return mid, mid
    return t0 + trim_s, t1 - trim_s


def _run_candidate(
    sig: _HoverSignals, st: _Steadiness, th: HoverThresholds, i0: int, i1: int
) -> HoverCandidate | None:
    """The candidate of the steady run ``[i0, i1)``, or None for a run under 1 s."""
    t = sig.t_s
    run = (float(t[i0]), float(t[i1 - 1]))
    w0, w1 = _window(*run, th.trim_s)
    ended = _ended_by(sig, st, th, i1, 1.0)
    spikes = np.zeros(t.shape, bool)
    for raw in st.raw.values():
        spikes[i0:i1] |= raw[i0:i1]
    frac = np.count_nonzero(spikes) / (i1 - i0)
    if w1 - w0 >= th.min_duration_s and frac <= MAX_SPIKE_FRACTION:
        sel = (t >= w0) & (t <= w1)
        reason = f"steady for {w1 - w0:.1f} s after trimming {th.trim_s:g} s at each end"
        return HoverCandidate(w0, w1, True, reason, _stats(sig, sel), run, ended)
    if run[1] - run[0] < 1.0:
        return None
    if w1 - w0 >= th.min_duration_s:
        reason = (
            f"spikes (a criterion failing for under {th.max_spike_s:g} s) in"
            f" {100 * frac:.0f}% of it, more than {100 * MAX_SPIKE_FRACTION:.0f}%"
        )
    else:
        reason = (
            f"steady for only {run[1] - run[0]:.1f} s ({w1 - w0:.1f} s after trimming"
            f" {th.trim_s:g} s at each end); needs {th.min_duration_s:g} s"
        )
    sel = np.zeros(t.shape, bool)
    sel[i0:i1] = True
    return HoverCandidate(
        w0, w1, False, f"{reason}; ended by {ended}", _stats(sig, sel), run, ended
    )


def _stats(sig: _HoverSignals, sel: np.ndarray) -> dict[str, float]:
    def agg(fn: Callable[[np.ndarray], Any], x: np.ndarray) -> float:
        x = x[sel]
        x = x[np.isfinite(x)]
        return float(fn(x)) if x.size else float("nan")

    return {
        "n_samples": int(np.count_nonzero(sel)),
        "mean_speed_m_s": agg(np.mean, sig.speed_m_s),
        "max_speed_m_s": agg(np.max, sig.speed_m_s),
        "max_rate_deg_s": agg(np.max, sig.rate_deg_s),
        "max_thrust_std": agg(np.max, sig.thrust_std),
        "mean_thrust_norm": agg(np.mean, sig.thrust),
    }


def _failures(sig: _HoverSignals, sel: np.ndarray, th: HoverThresholds) -> str:
    """Which criteria fail in a selection, and how often."""
    n = max(int(np.count_nonzero(sel)), 1)
    parts = []
    for name, sig_field, th_field, unit in _CRITERIA:
        x, lim = getattr(sig, sig_field), getattr(th, th_field)
        bad = sel & ~_ok(x, lim)
        if bad.any():
            worst = float(np.nanmax(x[bad]))
            parts.append(
                f"{name} above {lim:g}{(' ' + unit) if unit else ''} in"
                f" {100 * np.count_nonzero(bad) / n:.0f}% of it (max {worst:.3g})"
            )
    if not sig.flying[sel].all():
        parts.append("not armed and airborne throughout")
    return "; ".join(parts) or "steady only in pieces shorter than the minimum"


def hover_candidates(
    log: FlightLog, thresholds: HoverThresholds | None = None
) -> list[HoverCandidate]:
    """Every candidate steady-hover segment, kept or rejected with the reason, in time order.

    A sample is steady when the vehicle is armed and airborne, ``|v| < max_speed_m_s``, the
    mean body rate ``|omega|`` since the previous sample is below ``max_rate_deg_s`` and the
    rolling std of the thrust setpoint is below ``max_thrust_std``. A criterion failing for
    less than ``max_spike_s`` inside a run (a spike) does not end it; a run with spikes in more
    than :data:`MAX_SPIKE_FRACTION` of its samples is rejected. A run of steady samples, trimmed
    by ``trim_s`` at both ends, is kept when it lasts ``min_duration_s`` or more. Near misses
    (runs at up to twice every threshold lasting the minimum, holding no kept segment) are
    listed as rejected with the criteria that failed. Each candidate names what ended its run.
    """
    th = thresholds or HoverThresholds()
    sig = _hover_signals(log, th)
    t = sig.t_s
    st = _steadiness(sig, th)
    out = [c for i0, i1 in runs(st.steady) if (c := _run_candidate(sig, st, th, i0, i1))]
    loose = _steadiness(sig, th, scale=2.0)
    # kept runs, and runs long enough but rejected for spikes, are judged already
    kept = [c for c in out if c.kept or c.duration_s >= th.min_duration_s]
    for i0, i1 in runs(loose.steady):
        t0, t1 = float(t[i0]), float(t[i1 - 1])
        overlaps_kept = any(c.t0_s < t1 and c.t1_s > t0 for c in kept)
        if t1 - t0 < th.min_duration_s or overlaps_kept:
            continue
        sel = np.zeros(t.shape, bool)
        sel[i0:i1] = True
        w0, w1 = _window(t0, t1, th.trim_s)
        ended = _ended_by(sig, loose, th, i1, 2.0)
        reason = f"{_failures(sig, sel, th)}; ended by {ended}"
        out.append(HoverCandidate(w0, w1, False, reason, _stats(sig, sel), (t0, t1), ended))
    return sorted(out, key=lambda c: (c.t0_s, not c.kept))


#: The largest |T| a --window may name [s]: 2**63 microseconds, where ULog timestamps end.
MAX_WINDOW_S = 2**63 / 1e6


def parse_window(text: str) -> tuple[float, float]:
    """Parse ``"T0:T1"`` (seconds since the log start) into ``(t0_s, t1_s)``."""
    m = re.fullmatch(r"\s*([-+]?[\d.]+(?:e[-+]?\d+)?)\s*:\s*([-+]?[\d.]+(?:e[-+]?\d+)?)\s*", text)
    if not m:
        raise ConfigError(
            f"--window {text!r}: expected T0:T1 in seconds since the log start, e.g. 20:50"
        )
    t0, t1 = float(m.group(1)), float(m.group(2))
    if not (abs(t0) <= MAX_WINDOW_S and abs(t1) <= MAX_WINDOW_S):
        raise ConfigError(
            f"--window {text!r}: expected seconds within +-{MAX_WINDOW_S:g}"
            " (the range of a ULog's microsecond timestamps)"
        )
    if not t1 > t0:
        raise ConfigError(f"--window {text!r}: expected T0 < T1, got {t0:g} and {t1:g}")
    return t0, t1


def in_window(t_s: np.ndarray, window: tuple[float, float]) -> np.ndarray:
    """Times inside ``[T0, T1]`` (inclusive), compared in whole microseconds since the start.

    Timestamps are whole microseconds, so the bounds are rounded to microseconds too; a window
    copied from another tool's float seconds then selects the same samples.
    """
    t_us = np.round(np.asarray(t_s, dtype=float) * 1e6)
    return (t_us >= round(window[0] * 1e6)) & (t_us <= round(window[1] * 1e6))


def window_candidate(
    log: FlightLog, t0_s: float, t1_s: float, thresholds: HoverThresholds | None = None
) -> HoverCandidate:
    """A user-given window ``[t0_s, t1_s]`` (inclusive) as a kept candidate, bypassing detection."""
    t = log.pos_ned_m.t_s
    sel = in_window(t, (t0_s, t1_s))
    if not sel.any():  # a bad option value for this log: exit 2, as in analyze
        raise ConfigError(
            f"{log.path}: --window {t0_s:g}:{t1_s:g} holds no local-position sample"
            f" (the log has them from {t[0]:.1f} to {t[-1]:.1f} s)"
        )
    sig = _hover_signals(log, thresholds or HoverThresholds())
    stats = _stats(sig, sel)
    reason = "given by --window"
    if not sig.flying[sel].all():
        reason += " (not armed and airborne throughout)"
    first, last = _extent_s(log)  # the window as far as the log has data
    span = (max(float(t0_s), first), min(float(t1_s), last))
    return HoverCandidate(*span, True, reason, stats, span, "the end of --window")


def _extent_s(log: FlightLog) -> tuple[float, float]:
    """[first, last] sample time of any signal of the log [s]."""
    series = [getattr(log, name) for name in log.sources]
    times = [s.t_s for s in series if s is not None and len(s)]
    return min(float(t[0]) for t in times), max(float(t[-1]) for t in times)
