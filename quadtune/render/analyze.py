"""Formatting of ``analyze`` results: the JSON document, the terminal tables and the HTML report.

JSON floats are written unrounded (NaN and infinities as ``null``); the text tables round for
reading and are deterministic (no timings, no absolute paths beyond what the user typed).
"""

from __future__ import annotations

import io
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rich.console import RenderableType

from quadtune.analysis.flown import Guarantee, Lap, Part, StretchPart, TrackingStats
from quadtune.analysis.result import AnalysisResult, AttitudeStats, HoverResult, ModeSegment
from quadtune.analysis.truth import Truth
from quadtune.commands.analyze import SCHEMA
from quadtune.core.frames import EULER_AXES
from quadtune.core.numbers import finite_or_none, fixed
from quadtune.ulog.segments import HoverCandidate

__all__ = ["result_to_json", "render_text", "text_renderables", "TEXT_WIDTH"]

#: Columns of the analyze tables when stdout is not a terminal, and of the golden files.
TEXT_WIDTH = 100

_num = finite_or_none


def _nums(xs: Iterable[float]) -> list[float | None]:
    return [_num(x) for x in xs]


def _tracking_json(t: TrackingStats, config: bool) -> dict[str, Any]:
    out: dict[str, Any] = {
        "n_samples": t.n_samples,
        "rms_xy_m": _num(t.rms_xy_m),
        "rms_z_m": _num(t.rms_z_m),
        "max_xy_m": _num(t.max_xy_m),
        "max_z_m": _num(t.max_z_m),
    }
    if config:
        out["rms_speed_m_s"] = _num(t.rms_speed_m_s)
        out["max_speed_m_s"] = _num(t.max_speed_m_s)
        out["mean_xy_m"] = _num(t.mean_xy_m)
    return out


def _part_json(p: Part | None, config: bool) -> dict[str, Any] | None:
    if p is None:
        return None
    return {
        "window_s": _nums((p.t0_s, p.t1_s)),
        **_tracking_json(p.tracking, config),
        "axes": _axes_json(p.tracking, config),
    }


def _lap_json(lap: Lap) -> dict[str, Any]:
    t = lap.tracking
    return {
        "lap": lap.index,
        "window_s": _nums((lap.t0_s, lap.t1_s)),
        "complete": lap.complete,
        "steady": lap.steady,
        "n_samples": t.n_samples,
        "cross_track": {
            "rms_m": _num(t.rms_xy_m),
            "max_m": _num(t.max_xy_m),
            "mean_m": _num(t.mean_xy_m),
        },
        "altitude": {"rms_m": _num(t.rms_z_m), "max_m": _num(t.max_z_m)},
        "speed": {"rms_m_s": _num(t.rms_speed_m_s), "max_m_s": _num(t.max_speed_m_s)},
    }


def _stretch_json(p: StretchPart) -> dict[str, Any]:
    s = p.stretch
    return {
        "stretch": s.index,
        "window_s": _nums((s.t0_s, s.t1_s)),
        "v_ref_m_s": _num(s.v_ref_m_s),
        "parameters": {k: _num(v) for k, v in s.parameters.items()},
        **_tracking_json(p.tracking, True),
    }


def _fzv(d: Mapping[str, float], keys: str = "FZV") -> dict[str, float | None]:
    return {k: _num(d[k]) for k in keys if k in d}


def _guarantee_json(g: Guarantee | None) -> dict[str, Any] | None:
    if g is None:
        return None
    return {
        "t0_s": _num(g.t0_s),
        "x0": _fzv(g.x0),
        "xdot0": _fzv(g.xdot0, "FZ"),
        "settle_time_s": _num(g.settle_s["max"]),
        "settle_time_guaranteed_s": _num(g.settle_guaranteed_s["max"]),
        "settle_times_s": _fzv(g.settle_s),
        "settle_times_guaranteed_s": _fzv(g.settle_guaranteed_s),
        "transient_gap_max": _fzv(g.gap_max),
    }


def _flown_json(r: AnalysisResult) -> dict[str, Any]:
    """The headline and, with a config, the tracking interval, its parts, laps and guarantee."""
    config = r.reference == "config"
    h = r.headline
    out: dict[str, Any] = {
        "headline": None if h is None else {"part": h.name, **(_part_json(h, config) or {})},
        "tracking_interval": None,
        "transient": None,
        "steady": None,
        "laps": [],
        "guarantee": None,
        "direction": None,
        "tracked": None,
        "stretches": [],
    }
    f = r.flown
    if f is None:
        return out
    if f.tracked is not None:
        out["tracked"] = {
            "source": f.tracked.source,
            "window_s": _nums((f.tracked.t0_s, f.tracked.t1_s)),
        }
        out["stretches"] = [_stretch_json(p) for p in f.stretches]
    d = f.direction
    out.update(
        tracking_interval={
            "mode": f.mode,
            "window_s": _nums(f.interval_s),
            "band_m": _nums(f.band_m),
            "hold_s": f.options.hold_s,
            "band_exits": f.band_exits,
            "curve_length_m": _num(f.curve_length_m),
        },
        transient=_part_json(f.transient, True),
        steady=_part_json(f.steady, True),
        laps=[_lap_json(lap) for lap in f.laps],
        guarantee=_guarantee_json(f.guarantee),
        direction={
            "configured": d.configured,
            "flown": d.flown,
            "progress_m": _num(d.progress_m),
            "rms_speed_flown_m_s": _num(d.rms_speed_flown_m_s),
        },
    )
    return out


def _axes_json(t: TrackingStats, config: bool) -> dict[str, Any]:
    if config:
        return {
            "cross_track": {"rms_m": _num(t.rms_axis_m[0]), "max_m": _num(t.max_axis_m[0])},
            "altitude": {"rms_m": _num(t.rms_axis_m[2]), "max_m": _num(t.max_axis_m[2])},
            "speed": {"rms_m_s": _num(t.rms_speed_m_s), "max_m_s": _num(t.max_speed_m_s)},
        }
    return {
        a: {"rms_m": _num(t.rms_axis_m[k]), "max_m": _num(t.max_axis_m[k])}
        for k, a in enumerate("xyz")
    }


def _attitude_json(a: AttitudeStats | None) -> dict[str, Any] | None:
    if a is None:
        return None
    return {
        "n_samples": a.n_samples,
        "mean_deg": _nums(a.mean_deg),
        "rms_deg": _nums(a.rms_deg),
        "max_deg": _nums(a.max_deg),
    }


def _battery_json(r: AnalysisResult) -> dict[str, Any] | None:
    b = r.battery
    if b is None:
        return None
    return {
        "n_samples": b.n_samples,
        "min_v": _num(b.min_v),
        "max_v": _num(b.max_v),
        "n_brownout": b.n_brownout,
        "worst_warning": b.worst_warning,
        "problem": b.problem,
    }


def _log_json(r: AnalysisResult) -> dict[str, Any]:
    log = r.log
    return {
        "file": str(log.path),
        "px4_version": log.px4_version,
        "written_by": log.written_by,
        "start_timestamp_us": log.start_timestamp_us,
        "duration_s": _num(log.duration_s),
        "truncated": log.truncated,
        "corrupt": log.corrupt,
        "sources": log.sources,
        "invalid_samples_ignored": dict(log.invalid_ignored),
        "battery": _battery_json(r),
        "instances": {
            k: {"used": used, "available": list(ids)} for k, (used, ids) in log.instances.items()
        },
    }


def _segment_json(s: ModeSegment, config: bool) -> dict[str, Any]:
    return {
        "mode": s.mode,
        "t0_s": _num(s.t0_s),
        "t1_s": _num(s.t1_s),
        **_tracking_json(s.tracking, config),
        "axes": _axes_json(s.tracking, config),
        "attitude": _attitude_json(s.attitude),
    }


def _hover_json(h: HoverResult) -> dict[str, Any]:
    e = h.static_error_deg
    return {
        "t0_s": _num(h.t0_s),
        "t1_s": _num(h.t1_s),
        "source": h.source,
        "reason": h.reason,
        "n_samples": h.n_samples,
        "attitude_static_error_deg": _nums(c.mean for c in e) if e else None,
        "attitude_static_error_ci_deg": [_nums((c.ci_low, c.ci_high)) for c in e] if e else None,
        "n_eff": _nums(c.n_eff for c in e) if e else None,
        "ci_method": e[0].method if e else None,
        "ci_level": e[0].level if e else None,
    }


def _candidate_json(c: HoverCandidate) -> dict[str, Any]:
    steady = c.steady_s or (c.t0_s, c.t1_s)
    return {
        "t0_s": _num(c.t0_s),
        "t1_s": _num(c.t1_s),
        "steady_s": [_num(steady[0]), _num(steady[1])],
        "kept": c.kept,
        "reason": c.reason,
        "ended_by": c.ended_by,
        "stats": {k: int(v) if k == "n_samples" else _num(v) for k, v in c.stats.items()},
    }


def result_to_json(r: AnalysisResult) -> dict[str, Any]:
    """The ``analyze --json`` document (``quadtune.analyze/1``, see docs/commands/analyze.md)."""
    config = r.reference == "config"
    return {
        "schema": SCHEMA,
        "log": _log_json(r),
        "reference": r.reference,
        "reference_source": r.reference_source,
        "window_s": _nums(r.window_s) if r.window_s is not None else None,
        **_tracking_json(r.tracking, config),
        "axes": _axes_json(r.tracking, config),
        "flight_s": [[_num(i.t0_s), _num(i.t1_s)] for i in r.flight],
        "attitude_axes": list(EULER_AXES),
        "attitude": _attitude_json(r.attitude),
        "segments": [_segment_json(s, config) for s in r.segments],
        "hover_segments": [_hover_json(h) for h in r.hover],
        "hover_candidates": [_candidate_json(c) for c in r.candidates],
        **_flown_json(r),
        "truth": _truth_json(r.truth, config),
        "warnings": list(r.warnings),
    }


def _truth_json(t: Truth | None, config: bool) -> dict[str, Any] | None:
    if t is None:
        return None
    return {
        "source": t.source,
        "origin_offset_m": _nums(t.origin_offset_m),
        "part": t.part,
        "window_s": _nums((t.t0_s, t.t1_s)),
        **_tracking_json(t.tracking, config),
    }


# --- terminal ------------------------------------------------------------------------------------


def _f(x: float | None, digits: int = 3) -> str:
    return fixed(x, digits)


def _header(r: AnalysisResult, win: str) -> RenderableType:
    from rich.text import Text

    log = r.log
    head = Text()
    head.append(f"{log.path}", style="bold")
    head.append(
        f"  {log.written_by or 'PX4 ' + (log.px4_version or '?')}, {log.duration_s:.1f} s\n"
        f"reference: {r.reference} ({r.reference_source or 'none'}), window {win} s,"
        f" {r.tracking.n_samples} samples kept\n"
        f"flight (armed & airborne): " + ", ".join(f"{_span(i.t0_s, i.t1_s)} s" for i in r.flight)
    )
    return head


def _span(t0: float, t1: float, digits: int = 1) -> str:
    return f"{fixed(t0, digits)}..{fixed(t1, digits)}"


def _laps_table(r: AnalysisResult) -> RenderableType:
    from rich.markup import escape
    from rich.table import Table

    f = r.flown
    assert f is not None
    t = Table(
        title=escape("Laps [m, m/s]; cross-track + outside / left"),
        title_justify="left",
        caption="* partial lap, t: starts in the transient",
        caption_justify="left",
    )
    cols = ("lap", "t [s]", "n", "RMS cross", "max cross", "mean cross", "RMS alt", "max alt")
    for col in (*cols, "RMS speed"):
        left = col in ("lap", "t [s]")
        t.add_column(escape(col), justify="left" if left else "right", no_wrap=True)
    for lap in f.laps:
        s = lap.tracking
        label = str(lap.index) + ("" if lap.complete else "*") + ("" if lap.steady else " t")
        t.add_row(
            label, _span(lap.t0_s, lap.t1_s), str(s.n_samples),
            *(_f(x, 4) for x in (s.rms_xy_m, s.max_xy_m, s.mean_xy_m, s.rms_z_m, s.max_z_m,
                                 s.rms_speed_m_s)),
        )  # fmt: skip
    return t


def _guarantee_table(r: AnalysisResult) -> RenderableType:
    from rich.markup import escape
    from rich.table import Table

    f = r.flown
    assert f is not None and f.guarantee is not None
    g = f.guarantee
    title = (
        f"Transient from {f.mode} at {g.t0_s:.2f} s against the guarantee"
        f" (band {f.band_m[0]:.3g} / {f.band_m[1]:.3g} m, {f.band_exits} exits after settling)"
    )
    t = Table(title=escape(title), title_justify="left")
    for col in ("deviation", "X(0)", "measured settle [s]", "guaranteed [s]", "max gap"):
        t.add_column(escape(col), justify="right")
    names = {"F": "F = f(x, y)", "Z": "Z altitude [m]", "V": "V speed [m/s]"}
    for k in "FZV":
        t.add_row(
            names[k], _f(g.x0[k], 4), _f(g.settle_s[k], 2), _f(g.settle_guaranteed_s[k], 2),
            _f(g.gap_max[k], 4),
        )  # fmt: skip
    return t


def _tracking_table(r: AnalysisResult, win: str) -> RenderableType:
    from rich.markup import escape
    from rich.table import Table

    config = r.reference == "config"
    xy, z = ("cross", "alt") if config else ("xy", "z")
    title = "Tracking error [m]" + (": cross-track, altitude, speed [m/s]" if config else "")
    t = Table(title=escape(title), title_justify="left")
    for col in ("segment", "t [s]", "n", f"RMS {xy}", f"max {xy}", f"RMS {z}", f"max {z}"):
        left = col in ("segment", "t [s]")
        t.add_column(escape(col), justify="left" if left else "right", no_wrap=left)
    if config:
        t.add_column("RMS speed", justify="right")

    def row(name: str, span: str, s: TrackingStats) -> list[str]:
        cells = [name, span, str(s.n_samples), _f(s.rms_xy_m, 4), _f(s.max_xy_m, 4)]
        cells += [_f(s.rms_z_m, 4), _f(s.max_z_m, 4)]
        return cells + ([_f(s.rms_speed_m_s, 4)] if config else [])

    h = r.headline
    if h is not None:
        name = h.name.replace("_", " ")
        t.add_row(*row(f"{name} (headline)", _span(h.t0_s, h.t1_s), h.tracking), style="bold")
    tr_ = r.truth
    if tr_ is not None:
        t.add_row(*row("headline by the truth", _span(tr_.t0_s, tr_.t1_s), tr_.tracking))
    t.add_row(*row("all", win, r.tracking))
    f = r.flown
    if f is not None and f.transient is not None and f.steady is not None:
        tr = f.transient
        if tr.tracking.n_samples:
            t.add_row(*row("transient", _span(tr.t0_s, tr.t1_s), tr.tracking))
    for s in r.segments:
        if s.tracking.n_samples:
            t.add_row(*row(s.mode, _span(s.t0_s, s.t1_s), s.tracking))
    return t


def _params_text(params: Mapping[str, float]) -> str:
    return ", ".join(f"{k}={v:g}" for k, v in params.items()) or "-"


def _stretch_table(r: AnalysisResult) -> RenderableType:
    from rich.markup import escape
    from rich.table import Table

    f = r.flown
    assert f is not None and f.tracked is not None
    title = (
        f"Stretches of the tracked part ({f.tracked.source}"
        f" {_span(f.tracked.t0_s, f.tracked.t1_s)} s) [m, m/s]; speed error against each v_ref"
    )
    t = Table(title=escape(title), title_justify="left")
    cols = ("stretch", "t [s]", "v_ref", "n", "RMS cross", "RMS alt", "RMS speed", "parameters")
    for col in cols:
        left = col in ("stretch", "t [s]", "parameters")
        t.add_column(escape(col), justify="left" if left else "right", no_wrap=col != "parameters")
    for p in f.stretches:
        s, st = p.stretch, p.tracking
        t.add_row(
            str(s.index), _span(s.t0_s, s.t1_s), _f(s.v_ref_m_s, 3), str(st.n_samples),
            _f(st.rms_xy_m, 4), _f(st.rms_z_m, 4), _f(st.rms_speed_m_s, 4),
            escape(_params_text(s.parameters)),
        )  # fmt: skip
    return t


def _axis_table(r: AnalysisResult) -> RenderableType:
    from rich.markup import escape
    from rich.table import Table

    a = Table(title=escape("Per axis [m]"), title_justify="left")
    for col in ("position - setpoint", "RMS", "max |e|"):
        a.add_column(col, justify="right")
    for k, name in enumerate(("x north", "y east", "z down")):
        a.add_row(name, _f(r.tracking.rms_axis_m[k], 4), _f(r.tracking.max_axis_m[k], 4))
    return a


def _attitude_table(att: AttitudeStats) -> RenderableType:
    from rich.markup import escape
    from rich.table import Table

    at = Table(title=escape("Attitude error E [deg]"), title_justify="left")
    for col in ("axis", "mean", "RMS", "max |e|"):
        at.add_column(col, justify="right")
    for k, name in enumerate(EULER_AXES):
        at.add_row(name, _f(att.mean_deg[k]), _f(att.rms_deg[k]), _f(att.max_deg[k]))
    return at


def _hover_table(r: AnalysisResult) -> RenderableType:
    from rich.markup import escape
    from rich.table import Table

    h = Table(
        title=escape(
            "Static attitude error per hover segment [deg], 95 % CI, E = actual - setpoint"
        ),
        title_justify="left",
    )
    for col in ("t [s]", "source", "n", *EULER_AXES):
        h.add_column(escape(col), justify="right")
    for seg in r.hover:
        e = seg.static_error_deg
        cells = [f"{_f(c.mean)} ± {_f(c.half_width)}" for c in e] if e else ["-"] * 3
        h.add_row(_span(seg.t0_s, seg.t1_s), seg.source, str(seg.n_samples), *cells)
    return h


def _candidates(r: AnalysisResult) -> list[RenderableType]:
    from rich.markup import escape
    from rich.table import Table
    from rich.text import Text

    if not r.hover_asked:
        return []
    rejected = [c for c in r.candidates if not c.kept]
    if rejected:
        c = Table(title="Rejected hover candidates", title_justify="left")
        c.add_column(escape("t [s]"))
        c.add_column("why")
        for cand in rejected:
            c.add_row(_span(cand.t0_s, cand.t1_s), escape(cand.reason))
        return [c]
    if not r.hover:
        return [Text("no hover candidate (armed, airborne and slow)")]
    return []


def text_renderables(r: AnalysisResult) -> list[RenderableType]:
    """Rich renderables: a header, tracking, per-axis, attitude, hover and candidate tables."""
    win = _span(*r.window_s, digits=2) if r.window_s else "-"
    out: list[RenderableType] = [_header(r, win), _tracking_table(r, win)]
    if r.flown is not None and len(r.flown.stretches) > 1:
        out.append(_stretch_table(r))
    if r.flown is not None and r.flown.laps:
        out.append(_laps_table(r))
    if r.flown is not None and r.flown.guarantee is not None:
        out.append(_guarantee_table(r))
    if r.reference != "config":
        out.append(_axis_table(r))
    if r.attitude is not None:
        out.append(_attitude_table(r.attitude))
    if r.hover:
        out.append(_hover_table(r))
    return out + _candidates(r)


def render_text(r: AnalysisResult, width: int = TEXT_WIDTH) -> str:
    """The terminal summary as plain text (no colour), for golden files and logs."""
    from rich.console import Console

    buf = io.StringIO()
    console = Console(file=buf, width=width, color_system=None, force_terminal=False)
    for item in text_renderables(r):
        console.print(item)
    for w in r.warnings:
        console.print(f"warning: {w}", markup=False, highlight=False)
    return buf.getvalue()
