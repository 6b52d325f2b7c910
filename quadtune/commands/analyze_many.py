"""``quadtune analyze`` over many logs: one pandas table, one row per log and per mode segment.

Logs are analysed in worker processes (:func:`run_parallel`, a
``concurrent.futures.ProcessPoolExecutor``; a shared executor can take its place by providing
the same call). A log that cannot be analysed is one row with its error; the run goes on.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from quadtune.commands.analyze import AnalysisResult, AnalyzeOptions, TrackingStats, analyze_log
from quadtune.core.errors import LogError, QuadtuneError

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["COLUMNS", "ManyResult", "expand_logs", "log_rows", "analyze_many", "run_parallel"]

T = TypeVar("T")
R = TypeVar("R")

#: The table's columns, in order (README: "Many logs").
COLUMNS = (
    "file",
    "is_segment",
    "segment",
    "t0_s",
    "t1_s",
    "n_samples",
    "rms_xy_m",
    "max_xy_m",
    "mean_xy_m",
    "rms_z_m",
    "max_z_m",
    "rms_speed_m_s",
    "max_speed_m_s",
    "laps",
    "px4_version",
    "duration_s",
    "damaged",
    "error",
)


def expand_logs(inputs: Sequence[Path]) -> list[Path]:
    """Files as given; a directory becomes its ``*.ulg`` files (recursively, sorted)."""
    out: list[Path] = []
    for p in inputs:
        if p.is_dir():
            found = sorted(q for q in p.rglob("*.ulg") if q.is_file())
            if not found:
                raise LogError(f"{p}: is a directory with no .ulg file in it")
            out += found
        else:
            out.append(p)
    return out


def _stats_row(s: TrackingStats) -> dict[str, Any]:
    return {
        "n_samples": s.n_samples,
        "rms_xy_m": s.rms_xy_m,
        "max_xy_m": s.max_xy_m,
        "mean_xy_m": s.mean_xy_m,
        "rms_z_m": s.rms_z_m,
        "max_z_m": s.max_z_m,
        "rms_speed_m_s": s.rms_speed_m_s,
        "max_speed_m_s": s.max_speed_m_s,
    }


def _result_rows(path: Path, r: AnalysisResult) -> list[dict[str, Any]]:
    common = {
        "file": str(path),
        "px4_version": r.log.px4_version,
        "duration_s": r.log.duration_s,
        "damaged": r.damaged,
    }
    h = r.headline
    laps = sum(1 for lap in r.flown.laps if lap.complete) if r.flown is not None else 0
    head: dict[str, Any] = {**common, "is_segment": False, "laps": laps, "error": None}
    if h is None:
        head.update(segment=None, t0_s=math.nan, t1_s=math.nan, **_stats_row(r.tracking))
    else:
        head.update(segment=h.name, t0_s=h.t0_s, t1_s=h.t1_s, **_stats_row(h.tracking))
    rows = [head]
    for s in r.segments:
        rows.append(
            {**common, "is_segment": True, "segment": s.mode, "t0_s": s.t0_s, "t1_s": s.t1_s,
             "laps": None, "error": None, **_stats_row(s.tracking)}
        )  # fmt: skip
    return rows


def log_rows(path: Path, options: AnalyzeOptions) -> list[dict[str, Any]]:
    """The table rows of one log (worker function: picklable in and out, never raises for a
    bad log)."""
    try:
        return _result_rows(path, analyze_log(path, options))
    except QuadtuneError as exc:
        return [{"file": str(path), "is_segment": False, "error": str(exc)}]
    except Exception as exc:  # noqa: BLE001 - a broken log is a row, not the end of the run
        msg = f"{path}: {type(exc).__name__}: {exc}"
        return [{"file": str(path), "is_segment": False, "error": msg}]


def run_parallel(
    fn: Callable[[T], R],
    items: Sequence[T],
    jobs: int | None = None,
    on_done: Callable[[int, int], None] | None = None,
) -> list[R]:
    """``[fn(x) for x in items]`` in worker processes (``jobs``: default the CPU count), in order;
    ``on_done(done, total)`` after each. One job, or one item, runs in this process."""
    n = len(items)
    jobs = jobs or os.cpu_count() or 1
    if jobs <= 1 or n <= 1:
        out = []
        for k, x in enumerate(items):
            out.append(fn(x))
            if on_done:
                on_done(k + 1, n)
        return out
    from concurrent.futures import ProcessPoolExecutor, as_completed

    results: list[Any] = [None] * n
    with ProcessPoolExecutor(max_workers=min(jobs, n)) as pool:
        futures = {pool.submit(fn, x): k for k, x in enumerate(items)}
        for done, fut in enumerate(as_completed(futures), 1):
            results[futures[fut]] = fut.result()
            if on_done:
                on_done(done, n)
    return results


@dataclass(frozen=True)
class _Job:
    """One log and the options (a picklable callable for the workers)."""

    options: AnalyzeOptions

    def __call__(self, path: Path) -> list[dict[str, Any]]:
        return log_rows(path, self.options)


@dataclass(frozen=True)
class ManyResult:
    """The table (``COLUMNS``) and the logs that failed."""

    table: pd.DataFrame
    n_logs: int
    n_failed: int


def analyze_many(
    paths: Iterable[Path],
    options: AnalyzeOptions,
    jobs: int | None = None,
    on_done: Callable[[int, int], None] | None = None,
) -> ManyResult:
    """Analyse every log (in parallel) into one table, a row per log and per mode segment."""
    import pandas as pd

    logs = list(paths)
    per_log = run_parallel(_Job(options), logs, jobs, on_done)
    rows = [row for rows in per_log for row in rows]
    table = pd.DataFrame(rows, columns=list(COLUMNS))
    table["is_segment"] = table["is_segment"].astype(bool)
    failed = int(table["error"].notna().sum())
    return ManyResult(table=table, n_logs=len(logs), n_failed=failed)
