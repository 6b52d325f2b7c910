"""The analysis of one flight: commanded against flown, from a loaded PX4 ULog.

Two references:

- **PX4's own setpoints** (no config): ``trajectory_setpoint`` position (new ``position[0..2]``,
  old ``x, y, z``), or ``vehicle_local_position_setpoint`` x, y, z when the former is absent or
  never finite, linearly interpolated (``numpy.interp``) at each ``vehicle_local_position``
  timestamp, NaN outside the setpoint's time range (no extrapolation). A sample is kept when
  the vehicle is armed (``arming_state == 2``) and airborne (``landed == 0``) at its timestamp,
  its interpolated setpoint and position are finite, and it is inside ``--window`` if given.
  ``rms_xy_m = sqrt(mean(dx^2 + dy^2))``, ``rms_z_m = sqrt(mean(dz^2))``, d = position - setpoint.
- **A scenario config** (``--config``): cross-track error = exact distance from the horizontal
  position to the curve f = 0, altitude error = height - z_ref, speed error = tangential speed -
  v_ref (:mod:`quadtune.core.metrics`); ``rms_xy_m``/``rms_z_m`` are the RMS of the first two
  over the kept samples (armed, airborne, finite, in the window).

The headline is the steady part of the tracked part (:mod:`quadtune.analysis.flown`,
:mod:`quadtune.analysis.tracked`), the whole tracked part when the vehicle never settles, and
without a config the part where PX4's setpoint moves horizontally; the tracking modes only
when there is none.

Attitude: Z-Y-X Euler angles of ``q_d`` and ``q`` (:func:`quadtune.core.frames.euler_from_quat`);
at each ``vehicle_attitude`` sample the latest setpoint no older than 1 s is held, and the error
is ``E`` = actual - setpoint, wrapped to (-pi, pi] (:func:`quadtune.core.frames.attitude_error_rad`,
the sign ``trim`` uses too). The static error of a hover segment is its mean
over the segment's armed, airborne samples, with a 95 % confidence interval from the integrated
autocorrelation time (:func:`quadtune.estimate.stats.mean_ci`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadtune.analysis.flown import (
    Flown,
    Part,
    flown_part,
    interpolate_setpoint,
    tracking_mask,
    tracking_stats,
)
from quadtune.analysis.result import (
    AnalysisResult,
    AnalyzeOptions,
    AttitudeSeries,
    AttitudeStats,
    HoverResult,
    ModeSegment,
    TrackSeries,
)
from quadtune.analysis.tracked import Tracked, find_tracked, moving_setpoint
from quadtune.analysis.truth import truth_of_part
from quadtune.core import frames
from quadtune.core.errors import ConfigError
from quadtune.estimate.stats import mean_ci
from quadtune.ulog import segments as seg
from quadtune.ulog.battery import battery_state
from quadtune.ulog.reader import FlightLog

__all__ = ["analyze_flight", "interpolate_setpoint"]

#: A held attitude setpoint older than this is not compared [s].
MAX_SETPOINT_AGE_S = 1.0


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def _max_abs(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if x.size else math.nan


_tracking_stats = tracking_stats


def _in_window(t_s: np.ndarray, window: tuple[float, float] | None) -> np.ndarray:
    """Inside ``[T0, T1]``, compared in whole microseconds as the timestamps are logged."""
    if window is None:
        return np.ones(t_s.shape, bool)
    return seg.in_window(t_s, window)


def _px4_errors(log: FlightLog) -> tuple[np.ndarray, np.ndarray, str | None, list[str]]:
    """(N, 3) position - PX4 setpoint, the interpolated setpoint, its source, warnings."""
    t = log.pos_ned_m.t_s
    sp = log.setpoint_pos_ned_m
    if sp is None:
        ref = np.full((t.size, 3), np.nan)
        msg = (
            f"{log.path}: no finite position setpoint (trajectory_setpoint and"
            " vehicle_local_position_setpoint are absent or NaN, e.g. in MANUAL/STAB flight);"
            " no position tracking error"
        )
        return ref, ref, None, [msg]
    ref = interpolate_setpoint(sp.t_s, sp.values, t)
    return log.pos_ned_m.values - ref, ref, sp.source, []


@dataclass(frozen=True)
class _ConfigRef:
    """The config's curve, its errors at every local-position sample and the drawn path."""

    cfg: Any
    curve: Any
    te: Any
    path: np.ndarray


def _mtime_ns(path: Path) -> int:
    """The config file's modification time (0 for a bundled scenario's name)."""
    from quadtune.resources import scenario_path

    try:
        return scenario_path(Path(path)).stat().st_mtime_ns
    except OSError:
        return 0


@functools.lru_cache(maxsize=8)
def _reference(path: Path, overrides: tuple[str, ...], mtime_ns: int) -> tuple[Any, Any]:
    """The config and its traced curve, cached per process (many logs share one config)."""
    from quadtune.config import load_config
    from quadtune.core.trajectory import build_curve
    from quadtune.resources import scenario_path

    cfg = load_config(scenario_path(Path(path)), overrides)
    p0 = cfg.initial.pos_ned_m
    return cfg, build_curve(cfg.trajectory, (p0[0], p0[1]))


def _config_errors(
    log: FlightLog, options: AnalyzeOptions
) -> tuple[np.ndarray, np.ndarray, _ConfigRef]:
    """Signed cross-track / altitude / speed errors against the config's curve, and the curve."""
    from quadtune.core.metrics import tracking_errors
    from quadtune.core.movement import MovementField

    if options.config is None:
        raise ConfigError("a config reference needs --config CONFIG")
    cfg, curve = _reference(options.config, options.overrides, _mtime_ns(options.config))
    pos, vel = log.pos_ned_m.values, log.vel_ned_m_s.values
    te = tracking_errors(log.pos_ned_m.t_s, pos, vel, curve, cfg.movement)
    err = np.column_stack([te.cross_track_signed_m, np.full(pos.shape[0], np.nan), te.alt_err_m])
    pts = curve.points_m
    z_ref, _ = MovementField(cfg.movement).refs(pts[:, 0], pts[:, 1])
    path = np.column_stack([pts, frames.down_from_height(z_ref)])
    return err, np.asarray(te.speed_err_m_s, dtype=float), _ConfigRef(cfg, curve, te, path)


def _attitude_series(log: FlightLog, window: tuple[float, float] | None) -> AttitudeSeries | None:
    """Euler setpoint (held, <= 1 s old) and actual at each attitude sample, and their error."""
    if log.q_att is None or log.q_sp is None or len(log.q_sp) == 0:
        return None
    t = log.q_att.t_s
    eul = frames.euler_from_quat(log.q_att.values)
    i = np.searchsorted(log.q_sp.t_s, t, side="right") - 1
    ok = i >= 0
    ii = np.maximum(i, 0)
    fresh = ok & (t - log.q_sp.t_s[ii] <= MAX_SETPOINT_AGE_S)
    eul_sp = frames.euler_from_quat(log.q_sp.values[ii])
    eul_sp[~fresh] = np.nan
    err = frames.attitude_error_rad(eul, eul_sp)
    kept = seg.flight_mask(log, t) & _in_window(t, window) & np.isfinite(err).all(axis=1)
    return AttitudeSeries(t, eul_sp, eul, err, kept)


def _attitude_stats(att: AttitudeSeries, sel: np.ndarray) -> AttitudeStats:
    e = np.degrees(att.err_rad[sel])
    n = int(e.shape[0])

    def per(fn: Callable[[np.ndarray], Any]) -> tuple[float, float, float]:
        x, y, z = (float(fn(e[:, k])) if n else math.nan for k in range(3))
        return x, y, z

    return AttitudeStats(n, per(np.mean), per(_rms), per(_max_abs))


def _hover_results(
    log: FlightLog, att: AttitudeSeries | None, cands: Sequence[seg.HoverCandidate], source: str
) -> tuple[HoverResult, ...]:
    out = []
    for c in cands:
        if not c.kept:
            continue
        static = None
        n = 0
        if att is not None:
            sel = att.kept & seg.in_window(att.t_s, (c.t0_s, c.t1_s))
            n = int(np.count_nonzero(sel))
            static = tuple(mean_ci(att.err_rad[sel, k]).scaled(180 / math.pi) for k in range(3))
        out.append(HoverResult(c.t0_s, c.t1_s, source, c.reason, n, static))  # type: ignore[arg-type]
    return tuple(out)


def _check_window(log: FlightLog, options: AnalyzeOptions) -> None:
    """``--window`` must hold a local-position sample."""
    t = log.pos_ned_m.t_s
    window = options.window_s
    if window is not None and not _in_window(t, window).any():
        raise ConfigError(
            f"{log.path}: --window {window[0]:g}:{window[1]:g} holds no local-position sample"
            f" (they run from {t[0]:.2f} to {t[-1]:.2f} s)"
        )


@dataclass(frozen=True)
class _Errors:
    """Per local-position sample: axis errors, speed error (config), reference and kept mask."""

    reference: str
    source: str | None
    err: np.ndarray
    speed: np.ndarray | None
    ref: np.ndarray
    path: np.ndarray | None
    kept: np.ndarray
    config: _ConfigRef | None = None


def _position_errors(log: FlightLog, options: AnalyzeOptions, warnings: list[str]) -> _Errors:
    """Errors against the config or PX4's setpoint, and the samples that count."""
    t = log.pos_ned_m.t_s
    speed = path = cref = None
    if options.config is not None:
        err, speed, cref = _config_errors(log, options)
        path = cref.path
        reference, ref = "config", np.full((t.size, 3), np.nan)
        source: str | None = str(options.config)
    else:
        err, ref, source, w = _px4_errors(log)
        warnings += w
        reference = "px4_setpoint"
    finite = np.isfinite(log.pos_ned_m.values).all(axis=1) & np.isfinite(err[:, [0, 2]]).all(axis=1)
    kept = seg.flight_mask(log, t) & _in_window(t, options.window_s) & finite
    if reference == "px4_setpoint" and log.setpoint_pos_ned_m is not None and not kept.any():
        warnings.append(
            f"{log.path}: no armed, airborne sample has a finite position setpoint"
            f" from {log.setpoint_pos_ned_m.source}; no position tracking error"
        )
    if log.pos_xy_valid is not None and kept.any():
        invalid = kept & (seg.state_at(log.pos_xy_valid, t, fill=1) == 0)
        if invalid.any():
            warnings.append(
                f"{log.path}: vehicle_local_position.xy_valid is 0 in"
                f" {np.count_nonzero(invalid)} of {np.count_nonzero(kept)} kept samples"
            )
    return _Errors(reference, source, err, speed, ref, path, kept, cref)


def _mode_segments(
    log: FlightLog, e: _Errors, att: AttitudeSeries | None
) -> tuple[ModeSegment, ...]:
    """The errors per flight-mode interval; the last mode holds to the log's end, inclusive."""
    t = log.pos_ned_m.t_s
    segments = []
    modes = seg.armed_mode_intervals(log)
    for k, iv in enumerate(modes):
        last = k == len(modes) - 1

        def inside(x: np.ndarray, iv: seg.Interval = iv, last: bool = last) -> np.ndarray:
            return (x >= iv.t0_s) & ((x <= iv.t1_s) if last else (x < iv.t1_s))

        a = None if att is None else _attitude_stats(att, att.kept & inside(att.t_s))
        tracking = _tracking_stats(e.err, e.speed, e.kept & inside(t))
        segments.append(ModeSegment(iv.label, iv.t0_s, iv.t1_s, tracking, a))
    return tuple(segments)


def _hover(
    log: FlightLog, att: AttitudeSeries | None, options: AnalyzeOptions
) -> tuple[tuple[HoverResult, ...], tuple[seg.HoverCandidate, ...]]:
    """The ``--window`` as the one hover segment, or the detected ones."""
    window = options.window_s
    if window is not None:
        cands = [seg.window_candidate(log, window[0], window[1], options.hover)]
        return _hover_results(log, att, cands, "window"), tuple(cands)
    cands = seg.hover_candidates(log, options.hover)
    return _hover_results(log, att, cands, "detected"), tuple(cands)


def _track_series(log: FlightLog, e: _Errors) -> TrackSeries:
    """The plotted errors: horizontal (or cross-track) and vertical, NaN where not kept."""
    t, kept, err = log.pos_ned_m.t_s, e.kept, e.err
    xy = np.full(t.size, np.nan)
    z = np.full(t.size, np.nan)
    if e.reference == "config":
        xy[kept] = err[kept, 0]
    else:
        xy[kept] = np.hypot(err[kept, 0], err[kept, 1])
    z[kept] = err[kept, 2]
    speed = None
    if e.speed is not None:
        speed = np.full(t.size, np.nan)
        speed[kept] = e.speed[kept]
    return TrackSeries(t, log.pos_ned_m.values, e.ref, xy, z, kept, speed)


def _config_yaml(cfg: Any) -> str:
    from quadtune.config import scenario_to_yaml

    return scenario_to_yaml(cfg)


def _modes(log: FlightLog) -> list[tuple[str, float, float]]:
    return [(iv.label, iv.t0_s, iv.t1_s) for iv in seg.armed_mode_intervals(log)]


def _pair(series: Any) -> tuple[np.ndarray, np.ndarray] | None:
    return None if series is None or len(series) == 0 else (series.t_s, series.values)


def _tracked(log: FlightLog, e: _Errors, c: _ConfigRef) -> Tracked | None:
    """Where the reference runs along the config's curve (:mod:`quadtune.analysis.tracked`)."""
    from quadtune.core.movement import MovementField

    field_ = MovementField(c.cfg.movement)

    def v_ref_at(xy: np.ndarray) -> np.ndarray:
        return np.asarray(field_.refs(xy[:, 0], xy[:, 1])[1], dtype=float)

    return find_tracked(
        log.pos_ned_m.t_s, log.pos_ned_m.values, e.kept, c.curve,
        c.curve.trace_sign(c.cfg.movement.direction), v_ref_at, _pair(log.setpoint_pos_ned_m),
        _pair(log.law_engaged), _pair(log.law_v_ref_m_s), log.parameter_changes, log.parameters,
    )  # fmt: skip


def _headline(
    log: FlightLog, e: _Errors, options: AnalyzeOptions, warnings: list[str]
) -> tuple[Part | None, Flown | None]:
    """The steady part (config) or the tracking modes (PX4 setpoint), and the flown part."""
    t = log.pos_ned_m.t_s
    modes = _modes(log)
    flown = None
    if e.config is not None:
        c = e.config
        tracked = _tracked(log, e, c)
        flown = flown_part(
            t, log.pos_ned_m.values, log.vel_ned_m_s.values, e.err, c.te, e.kept, modes,
            c.curve, c.cfg, options.flown, tracked,
        )  # fmt: skip
        if flown is not None and flown.direction.message:
            warnings.append(f"{log.path}: {flown.direction.message}")
        if flown is not None and flown.steady is not None:
            return flown.steady, flown
        if flown is not None:
            o, b = options.flown, flown.band_m
            what = "the whole tracked part" if flown.tracked is not None else "the tracking modes"
            warnings.append(
                f"{log.path}: the vehicle never stayed {o.hold_s:g} s within the band"
                f" (cross-track {b[0]:.3g} m, altitude {b[1]:.3g} m) in {flown.mode};"
                f" the headline covers {what}"
            )
            if flown.tracked is not None and flown.transient is not None:
                tr = flown.transient
                return Part("tracked", tr.t0_s, tr.t1_s, tr.tracking), flown
        if flown is None or flown.tracked is None:
            warnings.append(
                f"{log.path}: no part of the flight runs along the curve at about v_ref"
                " (setpoint or vehicle); the headline covers the tracking modes"
            )
    sel = e.kept & (tracking_mask(t, modes, True) if modes else True)
    if not sel.any():
        return None, flown
    moving = _moving_part(log, e, sel)
    if moving is not None:
        return moving, flown
    stats = tracking_stats(e.err, e.speed, sel)
    return Part("tracking_modes", float(t[sel][0]), float(t[sel][-1]), stats), flown


def _moving_part(log: FlightLog, e: _Errors, sel: np.ndarray) -> Part | None:
    """PX4 reference: the part where the setpoint moves horizontally (no take-off, transit
    shorter than the main run, holds or landing), in tracking modes; None without one."""
    sp = log.setpoint_pos_ned_m
    if e.config is not None or sp is None:
        return None
    span = moving_setpoint(sp.t_s, sp.values)
    if span is None:
        return None
    t = log.pos_ned_m.t_s
    part = sel & (t >= span[0]) & (t <= span[1])
    if not part.any():
        return None
    stats = tracking_stats(e.err, e.speed, part)
    return Part("tracked", float(t[part][0]), float(t[part][-1]), stats)


def analyze_flight(log: FlightLog, options: AnalyzeOptions | None = None) -> AnalysisResult:
    """Analyse a loaded flight; raises NoFlightError when it was never armed and airborne."""
    options = options or AnalyzeOptions()
    if options.overrides and options.config is None:
        raise ConfigError(f"--set {options.overrides[0]!r}: overrides need --config CONFIG")
    flight = seg.require_flight(log)
    _check_window(log, options)
    warnings = list(log.warnings)
    e = _position_errors(log, options, warnings)
    att = _attitude_series(log, options.window_s)
    if att is None:
        warnings.append(f"{log.path}: no vehicle_attitude and attitude setpoint to compare")
    battery = battery_state(log, options.window_s)
    if battery is not None and battery.problem:
        warnings.append(f"{log.path}: {battery.problem}; the numbers may reflect it")
    hover, cands = _hover(log, att, options)
    headline, flown = _headline(log, e, options, warnings)
    truth = truth_of_part(
        log,
        headline,
        None if e.config is None else e.config.curve,
        None if e.config is None else e.config.cfg.movement,
    )
    t, kept, window = log.pos_ned_m.t_s, e.kept, options.window_s
    span = (float(t[kept][0]), float(t[kept][-1])) if window is None and kept.any() else window
    return AnalysisResult(
        log=log,
        reference=e.reference,
        reference_source=e.source,
        window_s=span,
        flight=tuple(flight),
        tracking=_tracking_stats(e.err, e.speed, kept),
        attitude=None if att is None else _attitude_stats(att, att.kept),
        segments=_mode_segments(log, e, att),
        hover=hover,
        candidates=cands,
        track=_track_series(log, e),
        att=att,
        commanded_path_ned_m=e.path,
        warnings=tuple(warnings),
        headline=headline,
        flown=flown,
        requested_window_s=window,
        config_yaml=None if e.config is None else _config_yaml(e.config.cfg),
        hover_asked=_hover_asked(options),
        battery=battery,
        truth=truth,
    )


def _hover_asked(options: AnalyzeOptions) -> bool:
    """No config (the log's own analysis, hovers included), a --window or hover thresholds of
    one's own; not a trajectory analysis with the defaults."""
    default = seg.HoverThresholds()
    return options.config is None or options.window_s is not None or options.hover != default
