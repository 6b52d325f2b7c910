"""Terminal text for ``quadtune simulate``: the metrics table and where the outputs went."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from rich.console import RenderableType
from rich.table import Table

#: Motor saturation over this fraction of the run is a warning (the guarantees assume none).
SATURATION_WARN_FRACTION = 0.01


def _fmt(v: object, unit: str = "") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.4g}{unit}" if isinstance(v, float) else str(v)


def _steady(m: Mapping[str, Any]) -> str:
    if m["steady_window_s"] is None:
        t0, stop = m["steady_start_s"], m["duration_s"]
        return f"never reached (from {t0:.4g} s; the run stopped at {stop:.4g} s)"
    t0, t1 = m["steady_window_s"]
    return f"{t0:.4g}-{t1:.4g} s"


def _motors(m: Mapping[str, Any]) -> str:
    sat = m["saturation"]["motors"]
    dur = m["duration_s"]
    pct = 100.0 * sat["time_s"] / dur if dur > 0 else 0.0
    return f"{sat['time_s']:.4g} s of {dur:.4g} s ({pct:.1f}%)"


def simulate_warnings(m: Mapping[str, Any]) -> list[str]:
    """What the summary must not let pass quietly: motor saturation over 1 % of the run."""
    sat = m["saturation"]["motors"]
    dur = m["duration_s"]
    if dur > 0 and sat["time_s"] > SATURATION_WARN_FRACTION * dur:
        return [
            f"motors saturated for {_motors(m)}: the settle-time guarantee and the tracking"
            " metrics assume unsaturated motors (lower movement.v_ref_m_s or the gains)"
        ]
    return []


def simulate_renderables(
    m: Mapping[str, Any],
    out_dir: Path,
    overrides: Sequence[str] = (),
    overwritten: Sequence[Path] = (),
) -> list[RenderableType]:
    """The metrics table of a simulation, its overrides and where its outputs went."""
    title = f"simulate: {m['model']} / {m['controller']}, {m['duration_s']:.4g} s"
    if m["diverged"]:
        title += f" of {m['duration_planned_s']:.4g} s: DIVERGED"
    table = Table(title=title)
    table.add_column("metric")
    table.add_column("value", justify="right")
    sat = m["saturation"]
    rows = [("stopped", str(m["diverged"]))] if m["diverged"] else []
    rows += [("steady window", _steady(m))]
    if m["n_samples"]:
        rows += [
            ("RMS cross-track", _fmt(m["rms_xy_m"], " m")),
            ("max cross-track", _fmt(m["max_xy_m"], " m")),
            ("RMS altitude error", _fmt(m["rms_z_m"], " m")),
            ("RMS speed error", _fmt(m["rms_speed_m_s"], " m/s")),
        ]
    rows += [
        ("settle time (measured)", _fmt(m["settle_time_s"], " s")),
        ("settle time (guaranteed)", _fmt(m["settle_time_guaranteed_s"], " s")),
        ("tilt / thrust limit steps", f"{sat['tilt']['steps']} / {sat['thrust']['steps']}"),
        ("motor saturation", _motors(m)),
        ("simulation wall time", _fmt(m["sim_wall_s"], " s")),
    ]
    for k, v in rows:
        table.add_row(k, v)
    out: list[RenderableType] = [table]
    if overrides:
        out.append("overrides (--set): " + ", ".join(overrides))
    where = f"outputs in {out_dir}/"
    if overwritten:
        where += " (overwrote the previous " + ", ".join(p.name for p in overwritten) + ")"
    out.append(where)
    return out
