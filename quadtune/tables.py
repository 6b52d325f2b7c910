"""Terminal tables (rich) for ``simulate`` and ``trim``; ``analyze`` has :mod:`quadtune.report`."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from rich.console import Console, RenderableType
from rich.table import Table
from rich.text import Text


def print_renderables(items: Iterable[RenderableType]) -> None:
    """Print to stdout; at least 110 columns wide when stdout is not a terminal."""
    console = Console()
    if not console.is_terminal:
        console.width = max(console.width, 110)
    for item in items:
        # plain strings are text, not rich markup: "[a, b]" intervals must print as they are
        console.print(Text(item) if isinstance(item, str) else item)


def _fmt(v: object, unit: str = "") -> str:
    if v is None:
        return "n/a"
    return f"{v:.4g}{unit}" if isinstance(v, float) else str(v)


def simulate_renderables(m: Mapping[str, Any], out_dir: Path) -> list[RenderableType]:
    """The metrics table of a simulation and where its outputs went."""
    table = Table(title=f"simulate: {m['model']} / {m['controller']}, {m['duration_s']:g} s")
    table.add_column("metric")
    table.add_column("value", justify="right")
    t0, t1 = m["steady_window_s"]
    sat = m["saturation"]
    rows = [
        ("steady window", f"{t0:g}-{t1:g} s"),
        ("RMS cross-track", _fmt(m["rms_xy_m"], " m")),
        ("max cross-track", _fmt(m["max_xy_m"], " m")),
        ("RMS altitude error", _fmt(m["rms_z_m"], " m")),
        ("RMS speed error", _fmt(m["rms_speed_m_s"], " m/s")),
        ("settle time (measured)", _fmt(m["settle_time_s"], " s")),
        ("settle time (guaranteed)", _fmt(m["settle_time_guaranteed_s"], " s")),
        ("tilt / thrust limit steps", f"{sat['tilt']['steps']} / {sat['thrust']['steps']}"),
        ("motor saturation steps", str(sat["motors"]["steps"])),
        ("simulation wall time", _fmt(m["sim_wall_s"], " s")),
    ]
    for k, v in rows:
        table.add_row(k, v)
    return [table, f"outputs in {out_dir}/"]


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
    for col in ("axis", "offset (N m)", "95% CI (N m)", "normalised", "95% CI", "E (deg)"):
        table.add_column(col, justify="right", no_wrap=True)

    def pick(key: str, i: int) -> Any:
        v = doc[key]
        return None if v is None else v[i]

    for i, axis in enumerate(("x (roll)", "y (pitch)", "z (yaw)")):
        table.add_row(
            axis,
            _num(pick("offset_nm", i)),
            _ci(pick("offset_ci_nm", i)),
            _num(pick("offset_norm", i)),
            _ci(pick("offset_norm_ci", i)),
            _num(pick("attitude_error_deg", i), "+.4f"),
        )
    out.append(table)
    out.append(
        f"hover thrust (MPC_THR_HOVER): {_num(doc['hover_thrust'], '.4f')}"
        f" 95% CI {_ci(doc['hover_thrust_ci'], '.4f')}"
    )
    for c in doc["candidates"]:
        mark = "used" if c["used"] else ("kept" if c["kept"] else "rejected")
        out.append(f"  candidate {c['t0_s']:.2f}-{c['t1_s']:.2f} s {mark}: {c['reason']}")
    if plot_path is not None:
        out.append(f"plot: {plot_path}")
    return out
