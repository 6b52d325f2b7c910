"""``analyze --compare``: the metric-delta table (terminal) and its JSON."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from quadtune.analysis.compare import Comparison
from quadtune.core.numbers import finite_or_none

if TYPE_CHECKING:
    from rich.console import RenderableType

__all__ = ["comparison_json", "comparison_table"]


def comparison_json(c: Comparison) -> dict[str, Any]:
    """``{"a", "b", "part_a", "part_b", "metrics": {key: {a, b, delta, relative}}}``."""
    return {
        "a": str(c.a.log.path),
        "b": str(c.b.log.path),
        "part_a": c.part_a,
        "part_b": c.part_b,
        "metrics": {
            r.key: {
                "a": finite_or_none(r.a),
                "b": finite_or_none(r.b),
                "delta": finite_or_none(r.delta),
                "relative": finite_or_none(r.relative),
            }
            for r in c.rows
        },
    }


def comparison_table(c: Comparison) -> RenderableType:
    """A: the log, B: the ``--compare`` log; delta = B - A."""
    from rich.markup import escape
    from rich.table import Table

    a, b = c.a.log.path.name, c.b.log.path.name
    title = f"Compared (headline): A {a} ({c.part_a}), B {b} ({c.part_b})"
    t = Table(title=escape(title), title_justify="left")
    for col in ("metric", "A", "B", "B - A", "(B - A) / A"):
        t.add_column(escape(col), justify="left" if col == "metric" else "right")

    def f(x: float, d: int = 4) -> str:
        return "-" if not math.isfinite(x) else f"{x:.{d}f}"

    for r in c.rows:
        digits = 0 if r.key == "n_samples" else 4
        rel = "-" if not math.isfinite(r.relative) else f"{100 * r.relative:+.1f} %"
        t.add_row(escape(r.label), f(r.a, digits), f(r.b, digits), f(r.delta, digits), rel)
    return t
