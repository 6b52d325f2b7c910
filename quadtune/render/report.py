"""The ``analyze --html`` report: one self-contained HTML document.

It opens on the summary: the headline, the laps and the guaranteed transient, as real
``<table>`` elements. Then the stretches, every mode segment with samples in a section of its
own, attitude and hover, the warnings, every plot as an embedded PNG under a heading taken from
its title, and last, collapsed, the run (quadtune version, command line, PX4 version), the config
and the log's MPC_*, MC_* and TRJ_* parameters. No external links, no empty section.
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from quadtune.analysis.compare import Comparison
from quadtune.analysis.flown import TrackingStats
from quadtune.analysis.result import AnalysisResult
from quadtune.core.frames import EULER_AXES
from quadtune.core.numbers import fixed
from quadtune.fileio import atomic_write_bytes

__all__ = ["KEY_PARAM_PREFIXES", "report_html", "write_report"]

#: Parameters shown in the header: every one whose name starts with one of these.
KEY_PARAM_PREFIXES = ("MPC_", "MC_", "TRJ_")

_CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1em; font-size: 13px; }
th, td { border: 1px solid #ccc; padding: 2px 8px; text-align: right; }
th:first-child, td:first-child, table.text td, table.text th { text-align: left; }
caption { text-align: left; font-weight: 600; padding: 4px 0; }
pre { background: #f6f6f6; padding: 1em; overflow-x: auto; font-size: 12px; }
img { max-width: 100%; border: 1px solid #ddd; }
.warn { color: #a15c00; }
details { margin: 0.5em 0; }
p.lead { font-size: 15px; }
"""

_e = html.escape


def _f(x: float | int | None, digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return str(x) if isinstance(x, int) else fixed(x, digits)


def _table(
    caption: str, head: Sequence[str], rows: Sequence[Sequence[str]], text: bool = False
) -> str:
    """A real HTML table; ``rows`` are already-formatted cell strings (``text``: left-aligned)."""
    cls = " class='text'" if text else ""
    out = [f"<table{cls}><caption>{_e(caption)}</caption><thead><tr>"]
    out += [f"<th scope='col'>{_e(h)}</th>" for h in head]
    out.append("</tr></thead><tbody>")
    for row in rows:
        out.append("<tr>" + "".join(f"<td>{_e(c)}</td>" for c in row) + "</tr>")
    out.append("</tbody></table>")
    return "".join(out)


_STAT_HEAD = ("part", "t [s]", "n", "RMS xy", "max xy", "mean xy", "RMS z", "max z", "RMS speed")


def _span(t0: float, t1: float, digits: int = 2) -> str:
    return f"{fixed(t0, digits)}..{fixed(t1, digits)}"


def _stat_row(name: str, t0: float, t1: float, s: TrackingStats) -> list[str]:
    return [
        name, _span(t0, t1), str(s.n_samples), _f(s.rms_xy_m), _f(s.max_xy_m),
        _f(s.mean_xy_m), _f(s.rms_z_m), _f(s.max_z_m), _f(s.rms_speed_m_s),
    ]  # fmt: skip


def _run(r: AnalysisResult, command_line: str) -> list[str]:
    """The run, the config and the log's key parameters, collapsed, for the end."""
    from quadtune import __version__

    log = r.log
    info = [
        ("quadtune", __version__),
        ("command line", command_line or "-"),
        ("log", str(log.path)),
        ("PX4 version", log.px4_version or "unknown"),
        ("duration", f"{log.duration_s:.1f} s"),
        ("reference", f"{r.reference} ({r.reference_source or 'none'})"),
    ]
    info += [
        (f"{name}: PX4 flagged invalid", f"{n} sample(s), left out")
        for name, n in log.invalid_ignored.items()
    ]
    parts = [
        "<section id='run'><h2>Run and parameters</h2>",
        "<details><summary>Run</summary>",
        _table("Run", ("item", "value"), info, text=True),
        "</details>",
    ]
    if r.config_yaml is not None:
        parts.append("<details><summary>Config (resolved)</summary>")
        parts.append(f"<pre>{_e(r.config_yaml)}</pre></details>")
    params = sorted((k, v) for k, v in log.parameters.items() if k.startswith(KEY_PARAM_PREFIXES))
    if params:
        rows = [(k, f"{v:g}") for k, v in params]
        parts.append(f"<details><summary>Key parameters of the log ({len(rows)})</summary>")
        parts.append(
            _table("Key parameters of the log (MPC_*, MC_*, TRJ_*)", ("name", "value"), rows)
        )
        parts.append("</details>")
    else:
        parts.append("<p>The log holds no MPC_*, MC_* or TRJ_* parameter.</p>")
    parts.append("</section>")
    return parts


def _lead(r: AnalysisResult) -> str:
    """One sentence under the title: the log, PX4 and the headline's RMS."""
    log = r.log
    who = log.written_by or f"PX4 {log.px4_version or 'unknown'}"
    text = f"{log.path.name}, {who}, {log.duration_s:.1f} s."
    h = r.headline
    if h is not None:
        what = "cross-track" if r.reference == "config" else "horizontal"
        text += (
            f" Headline ({h.name.replace('_', ' ')}, {_span(h.t0_s, h.t1_s, 1)} s):"
            f" RMS {what} {_f(h.tracking.rms_xy_m)} m, RMS vertical {_f(h.tracking.rms_z_m)} m."
        )
    return f"<p class='lead'>{_e(text)}</p>"


def _summary(r: AnalysisResult) -> list[str]:
    rows = []
    h = r.headline
    if h is not None:
        rows.append(_stat_row(f"{h.name} (headline)", h.t0_s, h.t1_s, h.tracking))
    if r.window_s is not None:
        rows.append(_stat_row("all", r.window_s[0], r.window_s[1], r.tracking))
    f = r.flown
    if f is not None and f.transient is not None and f.steady is not None:
        tr = f.transient
        if tr.tracking.n_samples:
            rows.append(_stat_row("transient", tr.t0_s, tr.t1_s, tr.tracking))
    unit = (
        "cross-track (+ outside / left), altitude, speed" if r.reference == "config" else "x-y, z"
    )
    out = ["<section id='summary'><h2>Summary</h2>", _lead(r)]
    if f is not None and f.tracked is not None:
        t = f.tracked
        out.append(
            f"<p>Tracked part ({_e(t.source)}): {_span(t.t0_s, t.t1_s)} s in {_e(f.mode)}.</p>"
        )
    out.append(_table(f"Tracking error [m, m/s]: {unit}", _STAT_HEAD, rows))
    return [*out, *_laps(r), *_guarantee(r), "</section>"]


def _guarantee(r: AnalysisResult) -> list[str]:
    f = r.flown
    if f is None or f.guarantee is None:
        return []
    g = f.guarantee
    rows = [
        [k, _f(g.x0[k]), _f(g.settle_s[k], 2), _f(g.settle_guaranteed_s[k], 2), _f(g.gap_max[k])]
        for k in "FZV"
    ]
    cap = (
        f"{f.mode} from {g.t0_s:.2f} s; band {f.band_m[0]:.3g} m cross-track, {f.band_m[1]:.3g} m"
        f" altitude; {f.band_exits} exits after settling; direction flown: {f.direction.flown}"
    )
    head = ("deviation", "X(0)", "measured settle time [s]", "guaranteed [s]", "max gap")
    return ["<h3>Transient against the guarantee</h3>", _table(cap, head, rows)]


def _segments(r: AnalysisResult) -> list[str]:
    used = [s for s in r.segments if s.tracking.n_samples or (s.attitude and s.attitude.n_samples)]
    if not used:
        return []
    out = ["<section><h2>Flight modes</h2>"]
    for s in used:
        out.append(f"<section><h3>{_e(s.mode)} {_span(s.t0_s, s.t1_s, 1)} s</h3>")
        if s.tracking.n_samples:
            out.append(
                _table(
                    f"{s.mode}: tracking error",
                    _STAT_HEAD,
                    [_stat_row(s.mode, s.t0_s, s.t1_s, s.tracking)],
                )
            )
        if s.attitude is not None and s.attitude.n_samples:
            a = s.attitude
            rows = [
                [ax, _f(a.mean_deg[k], 3), _f(a.rms_deg[k], 3), _f(a.max_deg[k], 3)]
                for k, ax in enumerate(EULER_AXES)
            ]
            out.append(
                _table(
                    f"{s.mode}: attitude error E = actual - setpoint [deg]",
                    ("axis", "mean", "RMS", "max"),
                    rows,
                )
            )
        out.append("</section>")
    out.append("</section>")
    return out


def _laps(r: AnalysisResult) -> list[str]:
    f = r.flown
    if f is None or not f.laps:
        return []
    rows = []
    for lap in f.laps:
        state = ("complete" if lap.complete else "partial") + (
            "" if lap.steady else ", starts in the transient"
        )
        rows.append([*_stat_row(f"lap {lap.index}", lap.t0_s, lap.t1_s, lap.tracking), state])
    n = sum(lap.complete for lap in f.laps)
    return [
        f"<h3>Laps ({n} complete)</h3>",
        _table(f"Laps from the tracked part's start ({n} complete)", (*_STAT_HEAD, "lap"), rows),
    ]


def _stretches(r: AnalysisResult) -> list[str]:
    f = r.flown
    if f is None or len(f.stretches) < 2:
        return []
    rows = []
    for p in f.stretches:
        s = p.stretch
        params = ", ".join(f"{k}={v:g}" for k, v in s.parameters.items()) or "-"
        row = _stat_row(f"stretch {s.index}", s.t0_s, s.t1_s, p.tracking)
        rows.append([*row, _f(s.v_ref_m_s, 3), params])
    return [
        "<section><h2>Stretches</h2>",
        _table(
            "One reference each: speed error against its own v_ref [m, m/s]",
            (*_STAT_HEAD, "v_ref [m/s]", "parameters changed in flight (value here)"),
            rows,
        ),
        "</section>",
    ]


def _attitude_hover(r: AnalysisResult) -> list[str]:
    out = []
    if r.attitude is not None:
        a = r.attitude
        rows = [
            [ax, _f(a.mean_deg[k], 3), _f(a.rms_deg[k], 3), _f(a.max_deg[k], 3)]
            for k, ax in enumerate(EULER_AXES)
        ]
        out += [
            "<section><h2>Attitude</h2>",
            _table(
                "Attitude error E = actual - setpoint [deg], kept samples",
                ("axis", "mean", "RMS", "max"),
                rows,
            ),
            "</section>",
        ]
    if r.hover:
        rows = []
        for h in r.hover:
            e = h.static_error_deg
            cells = [f"{_f(c.mean, 3)} ± {_f(c.half_width, 3)}" for c in e] if e else ["-"] * 3
            rows.append([_span(h.t0_s, h.t1_s, 1), h.source, str(h.n_samples), *cells])
        out += [
            "<section><h2>Hover segments</h2>",
            _table(
                "Static attitude error E = actual - setpoint [deg], 95 % CI",
                ("t [s]", "source", "n", *EULER_AXES),
                rows,
            ),
            "</section>",
        ]
    return out


def _comparison(c: Comparison | None) -> list[str]:
    if c is None:
        return []
    rows = [
        [
            d.label,
            _f(d.a),
            _f(d.b),
            _f(d.delta),
            "-" if not math.isfinite(d.relative) else f"{100 * d.relative:+.1f} %",
        ]
        for d in c.rows
    ]
    cap = f"A {c.a.log.path.name} ({c.part_a}) against B {c.b.log.path.name} ({c.part_b})"
    return [
        "<section><h2>Comparison</h2>",
        _table(cap, ("metric", "A", "B", "B - A", "(B - A) / A"), rows),
        "</section>",
    ]


def _plots(pngs: Mapping[str, bytes], titles: Mapping[str, str]) -> list[str]:
    out = ["<section><h2>Plots</h2>"]
    for name, png in pngs.items():
        title = titles.get(name, name.replace("_", " "))
        b64 = base64.b64encode(png).decode("ascii")
        img = f"<img alt='{_e(title)}' src='data:image/png;base64,{b64}'>"
        out.append(f"<figure><h3>{_e(title)}</h3>{img}")
        out.append(f"<figcaption>{_e(title)}</figcaption></figure>")
    out.append("</section>")
    return out


def report_html(
    r: AnalysisResult,
    pngs: Mapping[str, bytes],
    titles: Mapping[str, str],
    command_line: str = "",
    comparison: Comparison | None = None,
) -> str:
    """The report as one HTML string."""
    title = f"quadtune analyze: {r.log.path.name}"
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{_e(title)}</title><style>{_CSS}</style></head><body>",
        f"<header><h1>{_e(title)}</h1></header>",
        "<main>",
        *_summary(r),
        *_stretches(r),
        *_comparison(comparison),
        *_segments(r),
        *_attitude_hover(r),
    ]
    if r.warnings:
        parts.append("<section><h2>Warnings</h2><ul>")
        parts += [f"<li class='warn'>{_e(w)}</li>" for w in r.warnings]
        parts.append("</ul></section>")
    parts += [*_plots(pngs, titles), *_run(r, command_line), "</main></body></html>\n"]
    return "\n".join(parts)


def write_report(
    r: AnalysisResult,
    pngs: Mapping[str, bytes],
    path: Path,
    titles: Mapping[str, str],
    command_line: str = "",
    comparison: Comparison | None = None,
) -> Path:
    """Write :func:`report_html` to ``path`` atomically; returns ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, report_html(r, pngs, titles, command_line, comparison).encode("utf-8"))
    return path
