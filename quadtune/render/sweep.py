"""The summary of a sweep as JSON and as terminal tables."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rich.console import RenderableType
from rich.table import Table


def summary_json(summary: dict[str, Any], files: Sequence[Path] = ()) -> str:
    """The summary mapping (plus the files written) as JSON text; NaN never appears."""
    doc = {**summary, "files": [str(p) for p in files]}
    return json.dumps(doc, indent=2, allow_nan=False)


def _fmt(v: Any) -> str:
    if v is None:
        return "n/a"
    return f"{v:.5g}" if isinstance(v, float) else str(v)


def summary_renderables(
    summary: dict[str, Any], files: Sequence[Path] = ()
) -> list[RenderableType]:
    """The best runs, the robust choice and where the files went."""
    metric = summary["metric"]
    head = (
        f"sweep {summary['config']}: {summary['runs']} runs ({summary['grid_points']} grid points"
        f" x {summary['draws']} draws), {summary['diverged']} diverged, {summary['wall_s']:g} s"
    )
    out: list[RenderableType] = [head]
    best = summary["best"]
    if best:
        table = Table(title=f"best runs by {metric}")
        for col in best[0]:
            table.add_column(col, justify="right")
        for row in best:
            table.add_row(*(_fmt(v) for v in row.values()))
        out.append(table)
    else:
        out.append(f"no run finished with a finite {metric}")
    robust = summary["robust"]
    if robust is not None:
        table = Table(title="robust choice: best worst case over the draws")
        table.add_column("key")
        table.add_column("value", justify="right")
        for k, v in robust.items():
            table.add_row(k, _fmt(v))
        out.append(table)
    out += [f"wrote {p}" for p in files]
    return out
