"""``quadtune trim`` as JSON and terminal text, and the summary of ``--write``."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import RenderableType
from rich.table import Table

from quadtune.commands.trim import TrimResult, TrimRun
from quadtune.configedit import WriteSummary
from quadtune.core.frames import EULER_AXES, deg_from_rad
from quadtune.core.numbers import finite_list, finite_or_none
from quadtune.estimate.stats import MeanCI
from quadtune.ulog.segments import HoverCandidate

_f = finite_or_none


def _vec(v: np.ndarray | None) -> list[float | None] | None:
    return None if v is None else finite_list(v)


def _ci_json(m: MeanCI | None) -> list[list[float | None]] | None:
    if m is None:
        return None
    return [[_f(lo), _f(hi)] for lo, hi in zip(m.ci_low, m.ci_high, strict=True)]


def _stat(key: str, v: float) -> float | int | None:
    return int(v) if key == "n_samples" else _f(v)


def _candidate(c: HoverCandidate, used: bool) -> dict[str, Any]:
    steady = c.steady_s or (c.t0_s, c.t1_s)
    return {
        "t0_s": _f(c.t0_s),
        "t1_s": _f(c.t1_s),
        "steady_s": [_f(steady[0]), _f(steady[1])],
        "kept": c.kept,
        "used": used,
        "reason": c.reason,
        "ended_by": c.ended_by,
        "stats": {k: _stat(k, v) for k, v in c.stats.items()},
    }


def _offset_json(r: TrimResult) -> dict[str, Any]:
    est = r.estimate
    off = None if est is None else est.offset_frd_nm
    return {
        "offset_nm": _vec(None if off is None else off.mean),
        "offset_ci_nm": _ci_json(off),
        "offset_norm": _vec(None if r.offset_norm is None else r.offset_norm.mean),
        "offset_norm_ci": _ci_json(r.offset_norm),
        "torque_scale_nm": _vec(r.torque_scale_frd_nm),
        "correction_nm": _vec(None if est is None else est.correction_frd_nm.mean),
        "correction_ci_nm": _ci_json(None if est is None else est.correction_frd_nm),
        "trim_flown_nm": _vec(None if est is None else est.trim_flown_frd_nm),
        "trim_flown_source": r.trim_flown_source,
        "window_terms_nm": _vec(r.window_terms_frd_nm),
        "attitude_error_deg": _vec(None if r.error_rad is None else deg_from_rad(r.error_rad.mean)),
        "attitude_error_ci_deg": _ci_json(
            None if r.error_rad is None else r.error_rad.scaled(180.0 / math.pi)
        ),
    }


def result_json(r: TrimResult) -> dict[str, Any]:
    """The estimate's part of ``quadtune trim --json`` (docs/commands/trim.md), NaN as null."""
    ht = r.hover_thrust
    doc: dict[str, Any] = {
        "log": str(r.log_path),
        "config": None if r.config_path is None else str(r.config_path),
        "method": r.method,
        "method_reason": r.method_reason,
        "window_s": [_f(r.window_s[0]), _f(r.window_s[1])],
        "window_source": r.window_source,
        "duration_s": _f(r.window_s[1] - r.window_s[0]),
        **_offset_json(r),
        "hover_thrust": None if ht is None else _f(ht.mean[0]),
        "hover_thrust_ci": None if ht is None else [_f(ht.ci_low[0]), _f(ht.ci_high[0])],
        "hover_thrust_n_samples": None if ht is None else ht.n,
        "hover_thrust_param": _f(r.hover_thrust_param),
        "hover_thrust_px4_estimate": _f(r.hover_thrust_px4_estimate),
        "hover_thrust_predicted": _f(r.hover_thrust_predicted),
        "significant": None if r.significant is None else list(r.significant),
        "n_samples": r.n_samples,
        "n_eff": _vec(ci.n_eff if (ci := r.offset_ci_source()) else None),
        "candidates": [_candidate(c, c is r.chosen) for c in r.candidates],
        "sources": dict(r.sources),
        "warnings": list(r.warnings),
    }
    return doc


def written_json(w: WriteSummary) -> dict[str, Any]:
    """What ``--write`` did: the config, its backup and each changed key."""
    return {
        "path": str(w.path),
        "target": None if w.target is None else str(w.target),
        "backup": str(w.backup_path),
        "changes": [{"key": c.key, "old": c.old, "new": c.new} for c in w.changes],
        "kept": list(w.kept),
    }


def trim_json(run: TrimRun) -> dict[str, Any]:
    """The whole ``quadtune trim --json`` document."""
    doc = result_json(run.result)
    doc["plot"] = None if run.plot_path is None else str(run.plot_path)
    doc["written"] = None if run.written is None else written_json(run.written)
    return doc


def _num(v: float | None, fmt: str = "+.5f") -> str:
    return "-" if v is None else format(v, fmt)


def _ci(pair: list[float] | None, fmt: str = "+.5f") -> str:
    return "-" if pair is None else f"[{_num(pair[0], fmt)}, {_num(pair[1], fmt)}]"


def trim_renderables(doc: Mapping[str, Any], plot_path: Path | None) -> list[RenderableType]:
    """The trim estimate (its JSON document) as a table, the hover thrust and the candidates."""
    t0, t1 = doc["window_s"]
    out: list[RenderableType] = [f"method {doc['method']}: {doc['method_reason']}"]
    table = Table(
        title=f"window {t0:.2f}-{t1:.2f} s ({doc['window_source']}), {doc['n_samples']} samples"
    )
    cols = (
        "axis",
        "offset (N m)",
        "95% CI (N m)",
        "normalised",
        "95% CI",
        "E (deg)",
        "significant",
    )
    for col in cols:
        table.add_column(col, justify="right", no_wrap=True)

    def pick(key: str, i: int) -> Any:
        v = doc[key]
        return None if v is None else v[i]

    sig = doc["significant"]
    for i, axis in enumerate(f"{a} ({n})" for a, n in zip("xyz", EULER_AXES, strict=True)):
        table.add_row(
            axis,
            _num(pick("offset_nm", i)),
            _ci(pick("offset_ci_nm", i)),
            _num(pick("offset_norm", i)),
            _ci(pick("offset_norm_ci", i)),
            _num(pick("attitude_error_deg", i), "+.4f"),
            "-" if sig is None else ("yes" if sig[i] else "no"),
        )
    out.append(table)
    if sig is not None and not all(sig):
        axes = ", ".join("xyz"[i] for i in range(3) if not sig[i])
        out.append(
            f"not significant ({axes}): the 95% CI of the correction holds 0;"
            " --write keeps the config's value there"
        )
    out.extend(_hover_lines(doc))
    for c in doc["candidates"]:
        mark = "used" if c["used"] else ("kept" if c["kept"] else "rejected")
        s0, s1 = c["steady_s"]
        out.append(
            f"  candidate {c['t0_s']:.2f}-{c['t1_s']:.2f} s (steady {s0:.2f}-{s1:.2f} s)"
            f" {mark}: {c['reason']}"
            + ("" if mark == "rejected" else f"; ended by {c['ended_by']}")
        )
    if plot_path is not None:
        out.append(f"plot: {plot_path}")
    return out


def _hover_lines(doc: Mapping[str, Any]) -> list[str]:
    """The measured hover thrust next to PX4's parameter, PX4's estimate and the config's."""
    h = doc["hover_thrust"]
    lines = [
        f"hover thrust (as MPC_THR_HOVER): {_num(h, '.4f')}"
        f" 95% CI {_ci(doc['hover_thrust_ci'], '.4f')}"
    ]
    for key, label in (
        ("hover_thrust_param", "log's MPC_THR_HOVER"),
        ("hover_thrust_px4_estimate", "PX4's hover_thrust_estimate (mean in the window)"),
        ("hover_thrust_predicted", "config's vehicle, m g / (4 T_max)"),
    ):
        v = doc[key]
        if v is not None:
            diff = "" if h is None else f" ({h - v:+.4f} measured - this)"
            lines.append(f"  {label}: {v:.4f}{diff}")
    return lines


def _show(v: Any) -> str:
    if v is None:
        return "(unset)"
    if isinstance(v, list):
        return "[" + ", ".join(_show(x) for x in v) + "]"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def written_lines(summary: WriteSummary) -> list[str]:
    """Human lines: one ``trim.key: old -> new`` per change, then the backup."""
    where = summary.path if summary.target is None else f"{summary.path} -> {summary.target}"
    lines = [f"{where}: trim written" + (" (through the symlink)" if summary.target else "")]
    for c in summary.changes:
        lines.append(f"  trim.{c.key}: {_show(c.old)} -> {_show(c.new)}")
    if summary.kept:
        lines.append(f"  kept (not significant): {', '.join('trim.' + k for k in summary.kept)}")
    lines.append(f"  backup of the previous file: {summary.backup_path}")
    lines.append(
        f"next: quadtune simulate {summary.path} to check the trimmed config, then"
        f" quadtune upload {summary.path} --connect URL"
    )
    return lines
