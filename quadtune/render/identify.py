"""``quadtune identify`` as JSON and terminal text, and the summary of ``--write``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rich.console import RenderableType
from rich.table import Table

from quadtune.commands.identify import AXES, Estimate, IdentifyResult
from quadtune.configedit import WriteSummary
from quadtune.core.numbers import finite_or_none

_f = finite_or_none

__all__ = ["identify_json", "identify_renderables", "written_lines"]


def _plain(v: Any) -> Any:
    if isinstance(v, float):
        return _f(v)
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, Mapping):
        return {k: _plain(x) for k, x in v.items()}
    if hasattr(v, "item"):  # a numpy scalar
        return _plain(v.item())
    return v


def estimate_json(e: Estimate) -> dict[str, Any]:
    """One estimate: value, 95 % CI, samples, why null, and its by-products."""
    return {
        "value": _f(e.value),
        "ci_95": None if e.ci is None else [_f(e.ci[0]), _f(e.ci[1])],
        "n_samples": e.n_samples,
        "reason": e.reason,
        "note": e.note,
        **{k: _plain(v) for k, v in e.detail.items()},
    }


def _step_json(e: Estimate) -> dict[str, Any]:
    doc = estimate_json(e)
    doc["rise_time_s"] = doc.pop("value")
    doc.pop("ci_95")
    return doc


def identify_json(r: IdentifyResult) -> dict[str, Any]:
    """The whole ``quadtune identify --json`` document."""
    from quadtune.commands.identify import model_values

    return {
        "log": str(r.log_path),
        "config": None if r.config_path is None else str(r.config_path),
        "window_s": None if r.window_s is None else [_f(r.window_s[0]), _f(r.window_s[1])],
        "flying_s": [[_f(a), _f(b)] for a, b in r.flying_s],
        "hover_thrust": estimate_json(r.hover_thrust),
        "attitude_lag_s": {a: estimate_json(r.attitude_lag[a]) for a in AXES},
        "rate_step_response": {a: _step_json(r.rate_step[a]) for a in AXES},
        "drag_coeff_n_s_m": estimate_json(r.drag),
        "motor_time_constant_s": estimate_json(r.motor_time_constant),
        "model": model_values(r),
        "sources": dict(r.sources),
        "warnings": list(r.warnings),
        "plots": [str(p) for p in r.plot_paths],
        "written": None if r.written is None else _written_json(r.written),
    }


def _written_json(w: WriteSummary) -> dict[str, Any]:
    return {
        "path": str(w.path),
        "target": None if w.target is None else str(w.target),
        "backup": str(w.backup_path),
        "changes": [{"key": c.keypath, "old": c.old, "new": c.new} for c in w.changes],
    }


def _num(v: float | None, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def _row(name: str, e: Estimate, fmt: str, unit: str) -> tuple[str, str, str, str, str]:
    if e.value is None:
        return name, "null", "", "", e.reason or ""
    ci = "" if e.ci is None else f"[{_num(e.ci[0], fmt)}, {_num(e.ci[1], fmt)}]"
    return name, f"{e.value:{fmt}} {unit}", ci, str(e.n_samples), e.note or ""


def identify_renderables(doc: Mapping[str, Any], r: IdentifyResult) -> list[RenderableType]:
    """A table of every estimate (value, 95 % CI, samples, or why null) and the details."""
    spans = ", ".join(f"{a:.1f}-{b:.1f} s" for a, b in r.flying_s) or "none"
    out: list[RenderableType] = [f"{r.log_path}: flying {spans}"]
    table = Table(title="identified model")
    for col in ("estimate", "value", "95% CI", "samples", "why null / note"):
        table.add_column(col, no_wrap=col != "why null / note")
    table.add_row(*_row("hover thrust", r.hover_thrust, ".4f", ""))
    for a in AXES:
        table.add_row(*_row(f"attitude lag {a}", r.attitude_lag[a], ".3f", "s"))
    for a in AXES:
        table.add_row(*_row(f"rate step rise {a}", r.rate_step[a], ".3f", "s"))
    table.add_row(*_row("drag", r.drag, ".3f", "N s/m"))
    table.add_row(*_row("motor time constant", r.motor_time_constant, ".4f", "s"))
    out.append(table)
    out.extend(_details(doc))
    for p in r.plot_paths:
        out.append(f"plot: {p}")
    return out


def _details(doc: Mapping[str, Any]) -> list[str]:
    lines = []
    h = doc["hover_thrust"]
    for key, label in (("mpc_thr_hover", "log's MPC_THR_HOVER"),
                       ("px4_hover_thrust_estimate", "PX4's hover_thrust_estimate")):  # fmt: skip
        if h.get(key) is not None:
            lines.append(f"  hover thrust vs {label}: {h[key]:.4f}")
    for a in AXES:
        d = doc["attitude_lag_s"][a]
        if d.get("time_constant_s") is not None:
            lines.append(
                f"  attitude {a}: T {d['time_constant_s']:.3f} s + dead time"
                f" {d['dead_time_s']:.3f} s, R^2 {d['r2']:.3f}"
            )
    for a in AXES:
        d = doc["rate_step_response"][a]
        if d.get("final_value") is not None:
            lines.append(
                f"  rate step {a}: final {d['final_value']:.2f},"
                f" overshoot {_num(d['overshoot_pct'], '.0f')} %,"
                f" settling {_num(d['settling_time_s'], '.3f')} s,"
                f" {d['frames_used']}/{d['frames_total']} frames"
            )
    return lines


def written_lines(summary: WriteSummary, config_name: str) -> list[str]:
    """Human lines: one ``key: old -> new`` per change, the backup and the next step."""
    where = summary.path if summary.target is None else f"{summary.path} -> {summary.target}"
    lines = [f"{where}: identified model written"]
    for c in summary.changes:
        lines.append(f"  {c.keypath}: {c.old} -> {c.new}")
    lines.append(f"  backup of the previous file: {summary.backup_path}")
    lines.append(
        f"next: quadtune design {config_name} to check the budgets with the identified lag and"
        f" drag, then quadtune fly {config_name} --connect URL"
    )
    return lines
