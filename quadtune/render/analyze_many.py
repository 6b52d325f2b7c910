"""The many-log table: terminal text, JSON records, CSV and Parquet files."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadtune.analysis.table import COLUMNS
from quadtune.commands.analyze import ManyResult
from quadtune.core.numbers import finite_or_none
from quadtune.fileio import atomic_write_bytes

if TYPE_CHECKING:
    import pandas as pd
    from rich.console import RenderableType

__all__ = ["TEXT_WIDTH", "table_json", "table_renderable", "write_table"]

TEXT_WIDTH = 120
SCHEMA = "quadtune.analyze-many/1"


def _cell(v: Any) -> Any:
    if isinstance(v, float):
        return finite_or_none(v)
    if hasattr(v, "item"):  # numpy scalars
        return _cell(v.item())
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else v


def table_json(res: ManyResult) -> dict[str, Any]:
    """``{"schema", "n_logs", "n_failed", "rows": [{column: value}]}``; NaN is null."""
    rows = [{c: _cell(r[c]) for c in COLUMNS} for r in res.table.to_dict("records")]
    return {"schema": SCHEMA, "n_logs": res.n_logs, "n_failed": res.n_failed, "rows": rows}


def _f(x: Any, d: int = 4) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{d}f}"


def table_renderable(res: ManyResult) -> RenderableType:
    """Rich tables: a bold row per log (its headline) with a row per mode segment under it, then
    the logs that failed with their errors."""
    from rich.console import Group
    from rich.markup import escape
    from rich.table import Table

    t = Table(
        title=escape(f"{res.n_logs} logs, {res.n_failed} failed [m, m/s]"), title_justify="left"
    )
    cols = ("file / segment", "t [s]", "n", "RMS xy", "max xy", "RMS z", "max z", "RMS v", "laps")
    for col in cols:
        t.add_column(escape(col), justify="left" if col in cols[:2] else "right")
    failed = Table(title="Logs that could not be analysed", title_justify="left")
    failed.add_column("file")
    failed.add_column("error")
    for r in res.table.to_dict("records"):
        if isinstance(r["error"], str):
            failed.add_row(escape(Path(r["file"]).name), escape(r["error"]))
            continue
        part = r["segment"] if isinstance(r["segment"], str) else "no kept sample"
        damaged = ", damaged" if r["damaged"] is True else ""
        name = f"  {part}" if r["is_segment"] else f"{Path(r['file']).name} ({part}{damaged})"
        span = f"{r['t0_s']:.1f}..{r['t1_s']:.1f}" if math.isfinite(r["t0_s"]) else "-"
        laps = "" if r["is_segment"] else str(int(r["laps"]))
        t.add_row(
            escape(name), span, str(int(r["n_samples"])), _f(r["rms_xy_m"]), _f(r["max_xy_m"]),
            _f(r["rms_z_m"]), _f(r["max_z_m"]), _f(r["rms_speed_m_s"]), laps,
            style=None if r["is_segment"] else "bold",
        )  # fmt: skip
    return Group(t, failed) if res.n_failed else t


def _export(table: pd.DataFrame, kind: str) -> bytes:
    import io

    if kind == "csv":
        return table.to_csv(index=False).encode("utf-8")
    buf = io.BytesIO()
    table.to_parquet(buf, index=False)
    return buf.getvalue()


def write_table(table: pd.DataFrame, csv: Path | None, parquet: Path | None) -> list[Path]:
    """Write the table as CSV and/or Parquet (atomically); returns the files written."""
    written = []
    for path, kind in ((csv, "csv"), (parquet, "parquet")):
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(path, _export(table, kind))
            written.append(path)
    return written
