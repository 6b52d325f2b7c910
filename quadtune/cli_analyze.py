"""``quadtune analyze`` on the command line: one log or many, outputs checked first.

The helpers of :func:`quadtune.cli.analyze`: they call the commands, hand the results to
render and plots, print, and set the exit code (quadtune errors become ``error:`` lines in
:mod:`quadtune.cli`).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

import typer

if TYPE_CHECKING:
    from quadtune.analysis.compare import Comparison
    from quadtune.analysis.result import AnalysisResult, AnalyzeOptions

__all__ = ["check_outputs", "review_fetcher", "analyze_one", "analyze_many"]


def check_outputs(
    out: Path | None, html: Path | None, csv: Path | None, parquet: Path | None
) -> None:
    """Every output path is usable before any work (one error line otherwise)."""
    from quadtune.core.errors import ConfigError
    from quadtune.fileio import check_writable

    if out is not None:
        check_writable(out, "--out directory", ConfigError, directory=True)
    for what, path in (("--html report", html), ("--csv table", csv), ("--parquet table", parquet)):
        if path is not None:
            check_writable(path, what, ConfigError)


def review_fetcher(review_url: str | None, cache: Path | None, quiet: bool):  # type: ignore[no-untyped-def]
    """A function from a LOG argument to a local path, downloading Flight Review logs."""

    def fetch(text: str) -> Path:
        from quadtune.ulog import review

        if not review.is_review_ref(text):
            return Path(text)
        ref = review.parse_review_ref(text, review_url)
        from quadtune.render.progress import download_bar

        with download_bar(enabled=not quiet, what=ref.log_id) as bar:
            path = review.fetch_review_log(ref, review.cache_dir(cache), progress=bar)
        return path

    return fetch


def analyze_one(
    log: Path,
    opts: AnalyzeOptions,
    other: Path | None,
    out: Path | None,
    html: Path | None,
    json_out: bool,
) -> None:
    """One log (and ``--compare``): tables or JSON, plots, report, warnings, exit code."""
    import json

    from quadtune.commands.analyze import analyze_log
    from quadtune.core.errors import CorruptLogError
    from quadtune.render import analyze as render_analyze
    from quadtune.render import print_renderables

    result = analyze_log(log, opts)
    comparison = None
    if other is not None:
        from quadtune.commands.compare import compare_results

        comparison = compare_results(result, analyze_log(other, opts))
    written = _files(result, out, html, comparison, _command_line())
    if json_out:
        doc = render_analyze.result_to_json(result)
        if comparison is not None:
            from quadtune.render.compare import comparison_json

            doc["comparison"] = comparison_json(comparison)
        typer.echo(json.dumps(doc, indent=2, allow_nan=False))
    else:
        items = render_analyze.text_renderables(result)
        if comparison is not None:
            from quadtune.render.compare import comparison_table

            items.append(comparison_table(comparison))
        print_renderables(items, min_width=render_analyze.TEXT_WIDTH)
    for path in written:
        typer.echo(f"note: wrote {path}", err=True)
    for w in result.warnings:
        typer.echo(f"warning: {w}", err=True)
    if result.damaged:  # the results of the valid part are out; the exit says it was damaged
        what = "truncated" if result.log.truncated else "corrupt"
        raise CorruptLogError(f"{log}: the log is {what}; the results above cover its valid part")


def _command_line() -> str:
    import shlex

    return " ".join(["quadtune", *(shlex.quote(a) for a in sys.argv[1:])])


def analyze_many(
    paths: list[Path],
    opts: AnalyzeOptions,
    compare: str | None,
    out: Path | None,
    html: Path | None,
    csv: Path | None,
    parquet: Path | None,
    jobs: int | None,
    json_out: bool,
    scheduler: str | None = None,
) -> None:
    """Many logs: one table on stdout (or JSON records), ``--csv``/``--parquet`` exports; on
    local worker processes (``jobs``) or a Dask cluster (``scheduler``)."""
    import json

    from quadtune.commands.analyze import analyze_many, expand_logs
    from quadtune.core.errors import ConfigError
    from quadtune.render import analyze_many as render_many
    from quadtune.render import print_renderables

    for option, value in (("--compare", compare), ("--out", out), ("--html", html)):
        if value is not None:
            raise ConfigError(f"{option} {value}: takes one log, not many")
    if jobs is not None and scheduler is not None:
        raise ConfigError(f"--jobs {jobs}: local worker processes, not with --scheduler")
    logs = expand_logs(paths)
    from quadtune.render.progress import count_bar

    with count_bar(enabled=not json_out, total=len(logs)) as bar:
        res = analyze_many(logs, opts, jobs=jobs, on_done=bar, scheduler=scheduler)
    written = render_many.write_table(res.table, csv, parquet)
    if json_out:
        typer.echo(json.dumps(render_many.table_json(res), indent=2, allow_nan=False))
    else:
        print_renderables([render_many.table_renderable(res)], min_width=render_many.TEXT_WIDTH)
    for path in written:
        typer.echo(f"note: wrote {path}", err=True)
    for msg in res.table["error"].dropna():  # each failed log once; the one error line last
        typer.echo(f"warning: {msg}", err=True)
    if res.n_failed:
        typer.echo(
            f"error: {res.n_failed} of {res.n_logs} log(s) could not be analysed (see the"
            " warnings above and the table's error column)",
            err=True,
        )
        raise typer.Exit(12)


def _files(
    result: AnalysisResult,
    out: Path | None,
    html: Path | None,
    comparison: Comparison | None = None,
    command_line: str = "",
) -> list[Path]:
    """The ``--out DIR`` PNGs and the ``--html FILE`` report; returns the files written."""
    if out is None and html is None:
        return []
    from quadtune.plots.analyze import TITLES, figures
    from quadtune.plots.files import pngs, write_pngs
    from quadtune.render.report import write_report

    figs = figures(result)
    if comparison is not None:
        from quadtune.plots.analyze import comparison_figure

        figs["comparison"] = comparison_figure(comparison)
    images = pngs(figs)
    written = write_pngs(images, out) if out is not None else []
    if html is not None:
        written.append(write_report(result, images, html, TITLES, command_line, comparison))
    return written
