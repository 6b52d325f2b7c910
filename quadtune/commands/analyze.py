"""``quadtune analyze``: one log, or many into one table.

One log: :func:`analyze_log` loads it and :func:`quadtune.analysis.flight.analyze_flight`
analyses it (that module defines every number).

Many logs: one pandas table (:mod:`quadtune.analysis.table`), one row per log (per
constant-reference stretch when a log has several) and per mode segment. Logs go through the
project's executor (:func:`quadtune.parallel.map_chunks`): locally a private Dask cluster of
single-threaded worker processes (pyulog's parsing holds the GIL, so threads would not run in
parallel), or an existing cluster (``scheduler="tcp://HOST:PORT"``) whose workers read the logs
by their absolute paths. A log that cannot be analysed is one row with its error; the run goes
on.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadtune.analysis.flight import analyze_flight
from quadtune.analysis.result import AnalysisResult, AnalyzeOptions
from quadtune.analysis.table import COLUMNS, result_rows
from quadtune.core.errors import LogError, QuadtuneError
from quadtune.ulog.reader import load_flight

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "SCHEMA",
    "analyze_log",
    "ManyResult",
    "expand_logs",
    "log_rows",
    "analyze_many",
    "rows_chunk",
]

SCHEMA = "quadtune.analyze/1"


def analyze_log(
    path: Path | str, options: AnalyzeOptions | None = None, topics: Sequence[str] | None = None
) -> AnalysisResult:
    """Load the ULog at ``path`` and analyse it (:mod:`quadtune.analysis.flight` defines it)."""
    options = options or AnalyzeOptions()
    if Path(path).is_dir():
        raise LogError(
            f"{path}: is a directory, not a ULog file (several logs: LOG1 LOG2 ..., or DIR alone)"
        )
    log = load_flight(path, topics=topics, instances=options.instances)
    return analyze_flight(log, options)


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


def log_rows(path: Path, options: AnalyzeOptions) -> list[dict[str, Any]]:
    """The table rows of one log (worker function: picklable in and out, never raises for a
    bad log)."""
    try:
        return result_rows(path, analyze_log(path, options))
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
