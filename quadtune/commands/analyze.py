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

import contextlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadtune.analysis.compare import Comparison, compare_results
from quadtune.analysis.flight import analyze_flight
from quadtune.analysis.result import AnalysisResult, AnalyzeOptions
from quadtune.analysis.table import COLUMNS, result_rows
from quadtune.core.errors import ConfigError, LogError, QuadtuneError
from quadtune.fileio import check_writable
from quadtune.ulog import review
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
    "AnalyzeRequest",
    "OneLog",
    "analyze_logs",
    "fetch_log",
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


# --- the LOG arguments: one log (and --compare) or many ---------------------------------

#: A progress display around a piece of work: a context giving its callback (or None).
Bar = contextlib.AbstractContextManager[Any]


@dataclass(frozen=True)
class AnalyzeRequest:
    """The logs to analyse, where the outputs go and where the work runs."""

    logs: tuple[str, ...]
    compare: str | None = None
    out_dir: Path | None = None
    html: Path | None = None
    csv: Path | None = None
    parquet: Path | None = None
    jobs: int | None = None
    scheduler: str | None = None
    review_url: str | None = None
    cache_dir: Path | None = None


@dataclass(frozen=True)
class OneLog:
    """One log's analysis, and its comparison with ``--compare``'s log."""

    path: Path  # the log analysed (a Flight Review log: its copy in the cache)
    result: AnalysisResult
    comparison: Comparison | None = None


def _no_bar(*_args: object) -> Bar:
    return contextlib.nullcontext(None)


def check_outputs(request: AnalyzeRequest) -> None:
    """Every output path is usable before any work (one error line otherwise)."""
    if request.out_dir is not None:
        check_writable(request.out_dir, "--out directory", ConfigError, directory=True)
    for what, path in (
        ("--html report", request.html),
        ("--csv table", request.csv),
        ("--parquet table", request.parquet),
    ):
        if path is not None:
            check_writable(path, what, ConfigError)


def fetch_log(
    text: str,
    review_url: str | None = None,
    cache: Path | None = None,
    download: Callable[[str], Bar] = _no_bar,
) -> Path:
    """A LOG argument as a local path: a Flight Review log is downloaded into the cache
    (``download(log_id)``: its progress display)."""
    if not review.is_review_ref(text):
        return Path(text)
    ref = review.parse_review_ref(text, review_url)
    with download(ref.log_id) as bar:
        return review.fetch_review_log(ref, review.cache_dir(cache), progress=bar)


def analyze_logs(
    request: AnalyzeRequest,
    options: AnalyzeOptions,
    *,
    download: Callable[[str], Bar] = _no_bar,
    logs_bar: Callable[[int], Bar] = _no_bar,
) -> OneLog | ManyResult:
    """One log's analysis (:class:`OneLog`) or the many-log table (:class:`ManyResult`).

    ``download(log_id)`` and ``logs_bar(n_logs)`` are the progress displays of a Flight
    Review download and of the many-log run.
    """
    check_outputs(request)

    def fetch(text: str) -> Path:
        return fetch_log(text, request.review_url, request.cache_dir, download)

    paths = [fetch(x) for x in request.logs]
    tables = request.csv is not None or request.parquet is not None
    many = len(paths) > 1 or paths[0].is_dir() or tables
    if many or request.scheduler is not None:
        return _many(paths, options, request, logs_bar)
    other = None if request.compare is None else fetch(request.compare)
    result = analyze_log(paths[0], options)
    if other is None:
        return OneLog(paths[0], result)
    return OneLog(paths[0], result, compare_results(result, analyze_log(other, options)))


def _many(
    paths: list[Path],
    options: AnalyzeOptions,
    request: AnalyzeRequest,
    logs_bar: Callable[[int], Bar],
) -> ManyResult:
    """Many logs on local worker processes (``jobs``) or a Dask cluster (``scheduler``)."""
    for option, value in (
        ("--compare", request.compare),
        ("--out", request.out_dir),
        ("--html", request.html),
    ):
        if value is not None:
            raise ConfigError(f"{option} {value}: takes one log, not many")
    if request.jobs is not None and request.scheduler is not None:
        raise ConfigError(f"--jobs {request.jobs}: local worker processes, not with --scheduler")
    logs = expand_logs(paths)
    with logs_bar(len(logs)) as bar:
        return analyze_many(
            logs, options, jobs=request.jobs, on_done=bar, scheduler=request.scheduler
        )
