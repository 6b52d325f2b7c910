"""``quadtune analyze`` over many logs: one pandas table, one row per log (per constant-reference
stretch when a log has several) and per mode segment.

Logs go through the project's executor (:func:`quadtune.parallel.map_chunks`): locally a private
Dask cluster of single-threaded worker processes (pyulog's parsing holds the GIL, so threads
would not run in parallel), or an existing cluster (``scheduler="tcp://HOST:PORT"``) whose
workers read the logs by their absolute paths. A log that cannot be analysed is one row with
its error; the run goes on.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadtune.commands.analyze import AnalysisResult, AnalyzeOptions, TrackingStats, analyze_log
from quadtune.commands.tracked import Stretch
from quadtune.core.errors import LogError, QuadtuneError

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["COLUMNS", "ManyResult", "expand_logs", "log_rows", "analyze_many", "rows_chunk"]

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
    "stretch",
    "v_ref_m_s",
    "parameters",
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


def _params(params: Mapping[str, float]) -> str | None:
    return " ".join(f"{k}={v:g}" for k, v in params.items()) or None


def _stretch_row(head: dict[str, Any], s: Stretch, stats: TrackingStats) -> dict[str, Any]:
    return {
        **head, "segment": f"stretch {s.index}", "t0_s": s.t0_s, "t1_s": s.t1_s,
        "stretch": s.index, "v_ref_m_s": s.v_ref_m_s, "parameters": _params(s.parameters),
        **_stats_row(stats),
    }  # fmt: skip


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
    stretches = r.flown.stretches if r.flown is not None else ()
    if len(stretches) > 1:  # one row per constant-reference stretch
        rows = [_stretch_row(head, p.stretch, p.tracking) for p in stretches]
    elif h is None:
        head.update(segment=None, t0_s=math.nan, t1_s=math.nan, **_stats_row(r.tracking))
        rows = [head]
    else:
        head.update(segment=h.name, t0_s=h.t0_s, t1_s=h.t1_s, **_stats_row(h.tracking))
        if stretches:
            one = stretches[0].stretch
            head.update(
                stretch=one.index, v_ref_m_s=one.v_ref_m_s, parameters=_params(one.parameters)
            )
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


def rows_chunk(paths: list[str], options: AnalyzeOptions) -> list[list[dict[str, Any]]]:
    """One executor task: the rows of each log in ``paths`` (absolute paths), in order."""
    return [log_rows(Path(p), options) for p in paths]


def _for_workers(options: AnalyzeOptions) -> AnalyzeOptions:
    """``options`` with the config checked here once (a bad one is one error before any work)
    and named so that any worker can read it: an absolute path, or a bundled scenario's name."""
    if options.config is None:
        return options
    from quadtune.config import load_config
    from quadtune.resources import bundled_dir, scenario_path

    found = scenario_path(options.config)
    load_config(found, options.overrides)
    if found.parent == bundled_dir() and not options.config.exists():
        return options  # a bundled name: each worker resolves its own installed copy
    return replace(options, config=found.absolute())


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
    scheduler: str | None = None,
) -> ManyResult:
    """Analyse every log in parallel into one table, a row per log and per mode segment.

    ``jobs``: local worker processes (default: the usable cores, at most one per log; one runs
    in this process); ``scheduler``: an existing Dask cluster instead (``jobs`` unused).
    """
    import functools

    import pandas as pd

    from quadtune.parallel import check_scheduler_url, map_chunks, usable_cores

    if scheduler is not None:
        check_scheduler_url(scheduler)
    logs = [str(Path(p).absolute()) for p in paths]
    task = functools.partial(rows_chunk, options=_for_workers(options))
    workers = None if scheduler is not None else max(1, min(jobs or usable_cores(), len(logs)))
    per_log = map_chunks(task, logs, scheduler=scheduler, workers=workers, progress=on_done)
    rows = [row for rows in per_log for row in rows]
    table = pd.DataFrame(rows, columns=list(COLUMNS))
    table["is_segment"] = table["is_segment"].astype(bool)
    failed = int(table["error"].notna().sum())
    return ManyResult(table=table, n_logs=len(logs), n_failed=failed)
