"""Formatting of ``analyze`` results: the JSON document, the terminal tables and the HTML report.

JSON floats are written unrounded (NaN and infinities as ``null``); the text tables round for
reading and are deterministic (no timings, no absolute paths beyond what the user typed).
"""

from __future__ import annotations

import base64
import html
import io
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rich.console import RenderableType

from quadtune.commands.analyze import (
    SCHEMA,
    AnalysisResult,
    AttitudeStats,
    HoverResult,
    ModeSegment,
    TrackingStats,
)
from quadtune.core.frames import EULER_AXES
from quadtune.core.numbers import finite_or_none
from quadtune.fileio import atomic_write_bytes
from quadtune.ulog.segments import HoverCandidate

__all__ = ["result_to_json", "render_text", "text_renderables", "write_html", "TEXT_WIDTH"]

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
    """The ``analyze --json`` document (schema ``quadtune.analyze/1``, see the README)."""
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
        "warnings": list(r.warnings),
    }


# --- terminal ------------------------------------------------------------------------------------


def _f(x: float | None, digits: int = 3) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _header(r: AnalysisResult, win: str) -> RenderableType:
    from rich.text import Text

    log = r.log
    head = Text()
    head.append(f"{log.path}", style="bold")
    head.append(
        f"  {log.written_by or 'PX4 ' + (log.px4_version or '?')}, {log.duration_s:.1f} s\n"
        f"reference: {r.reference} ({r.reference_source or 'none'}), window {win} s,"
        f" {r.tracking.n_samples} samples kept\n"
        f"flight (armed & airborne): "
        + ", ".join(f"{i.t0_s:.1f}..{i.t1_s:.1f} s" for i in r.flight)
    )
    return head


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

    t.add_row(*row("all", win, r.tracking), style="bold")
    for s in r.segments:
        t.add_row(*row(s.mode, f"{s.t0_s:.1f}..{s.t1_s:.1f}", s.tracking))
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
        h.add_row(f"{seg.t0_s:.1f}..{seg.t1_s:.1f}", seg.source, str(seg.n_samples), *cells)
    return h


def _candidates(r: AnalysisResult) -> list[RenderableType]:
    from rich.markup import escape
    from rich.table import Table
    from rich.text import Text

    rejected = [c for c in r.candidates if not c.kept]
    if rejected:
        c = Table(title="Rejected hover candidates", title_justify="left")
        c.add_column(escape("t [s]"))
        c.add_column("why")
        for cand in rejected:
            c.add_row(f"{cand.t0_s:.1f}..{cand.t1_s:.1f}", escape(cand.reason))
        return [c]
    if not r.hover:
        return [Text("no hover candidate (armed, airborne and slow)")]
    return []


def text_renderables(r: AnalysisResult) -> list[RenderableType]:
    """Rich renderables: a header, tracking, per-axis, attitude, hover and candidate tables."""
    win = f"{r.window_s[0]:.2f}..{r.window_s[1]:.2f}" if r.window_s else "-"
    out: list[RenderableType] = [_header(r, win), _tracking_table(r, win)]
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


# --- files ---------------------------------------------------------------------------------------


_CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
pre { background: #f6f6f6; padding: 1em; overflow-x: auto; font-size: 12px; }
img { max-width: 100%; border: 1px solid #ddd; margin: 0.5em 0; }
.warn { color: #a15c00; }
"""


def write_html(r: AnalysisResult, pngs: Mapping[str, bytes], path: Path) -> Path:
    """One self-contained HTML file: the summary tables and every PNG embedded as base64."""
    title = f"quadtune analyze: {r.log.path.name}"
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        f"<pre>{html.escape(render_text(r, width=110))}</pre>",
    ]
    for w in r.warnings:
        parts.append(f"<p class='warn'>warning: {html.escape(w)}</p>")
    for name, png in pngs.items():
        b64 = base64.b64encode(png).decode("ascii")
        parts.append(f"<h2>{html.escape(name.replace('_', ' '))}</h2>")
        parts.append(f"<img alt='{html.escape(name)}' src='data:image/png;base64,{b64}'>")
    parts.append("</body></html>\n")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, "\n".join(parts).encode("utf-8"))
    return path
