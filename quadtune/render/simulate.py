"""Terminal text for ``quadtune simulate``: the metrics table and where the outputs went."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rich.console import RenderableType
from rich.table import Table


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
