"""``quadtune analyze``: a PX4 ULog's commanded and flown trajectory; many logs as one table."""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path
from typing import Annotated

import typer

from quadtune.analysis.flown import FlownOptions
from quadtune.analysis.result import AnalyzeOptions
from quadtune.cli.options import SetOpt, hover_options
from quadtune.cli.progress import download_bar, logs_bar
from quadtune.commands.analyze import AnalyzeRequest, ManyResult, OneLog, analyze_logs
from quadtune.core.errors import CorruptLogError, LogsFailed
from quadtune.render import analyze as render_analyze
from quadtune.render import analyze_many as render_many
from quadtune.render import print_renderables
from quadtune.render.compare import comparison_json, comparison_table
from quadtune.ulog.segments import HoverThresholds, parse_window


@hover_options
def analyze(
    logs: Annotated[
        list[str],
        typer.Argument(
            help="PX4 ULog(s), a directory of them, review:ID or a Flight Review URL.",
            show_default=False,
        ),
    ],
    config: Annotated[
        Path | None,
        typer.Option(
            "--config", "-c", help="Scenario YAML: compare against its curve, z_ref and v_ref."
        ),
    ] = None,
    set_: SetOpt = None,
    window: Annotated[
        str | None,
        typer.Option("--window", help="T0:T1 in seconds since the log start (inclusive)."),
    ] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
    out: Annotated[
        Path | None, typer.Option("--out", help="Write the PNG plots into this directory.")
    ] = None,
    html: Annotated[
        Path | None, typer.Option("--html", help="Write one self-contained HTML report.")
    ] = None,
    compare: Annotated[
        str | None,
        typer.Option("--compare", help="A second log: overlay both and print metric deltas."),
    ] = None,
    csv: Annotated[
        Path | None, typer.Option("--csv", help="Many logs: write the table as CSV.")
    ] = None,
    parquet: Annotated[
        Path | None, typer.Option("--parquet", help="Many logs: write the table as Parquet.")
    ] = None,
    jobs: Annotated[
        int | None,
        typer.Option("--jobs", "-j", min=1, help="Many logs: worker processes [default: CPUs]."),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", help="Many logs: Dask scheduler tcp://HOST:PORT."),
    ] = None,
    band: Annotated[
        float | None,
        typer.Option(
            "--band", min=0.0, help="Band around the curve, m [default: automatic, per axis]."
        ),
    ] = None,
    hold: Annotated[
        float, typer.Option("--hold", min=0.0, help="Seconds in the band that make it steady.")
    ] = 3.0,
    review_url: Annotated[
        str | None,
        typer.Option(
            "--review-url", help="Flight Review server for review:ID [env QUADTUNE_REVIEW_URL]."
        ),
    ] = None,
    cache_dir: Annotated[
        Path | None,
        typer.Option(
            "--cache-dir", help="Where downloaded logs are kept [env QUADTUNE_CACHE_DIR]."
        ),
    ] = None,
    *,
    hover: HoverThresholds,  # the --max-speed ... --max-spike options
) -> None:
    """Compare a PX4 ULog's commanded and flown trajectory, attitude and hover static error.

    Several logs or a directory give one table (one row per log and per mode segment).

    \b
    Exit codes:
      0   analysed
      2   bad option or config; --window holds no sample
      3   the log cannot be read (e.g. it does not exist)
      4   not a ULog
      5   truncated or corrupt (results of the valid part are printed when there are any)
      6   a needed topic is missing
      7   never armed or never airborne
      12  many logs: some could not be analysed
      21  many logs, --scheduler: the Dask cluster is unreachable or lost the work
    """
    opts = AnalyzeOptions(
        config=config,
        overrides=tuple(set_ or ()),
        window_s=None if window is None else parse_window(window),
        hover=hover,
        flown=FlownOptions(band_m=band, hold_s=hold),
    )
    request = AnalyzeRequest(
        logs=tuple(logs),
        compare=compare,
        out_dir=out,
        html=html,
        csv=csv,
        parquet=parquet,
        jobs=jobs,
        scheduler=scheduler,
        review_url=review_url,
        cache_dir=cache_dir,
    )
    outcome = analyze_logs(
        request,
        opts,
        download=lambda log_id: download_bar(enabled=not json_out, what=log_id),
        logs_bar=lambda n_logs: logs_bar(enabled=not json_out, total=n_logs),
    )
    if isinstance(outcome, ManyResult):
        _show_many(outcome, csv, parquet, json_out)
    else:
        _show_one(outcome, out, html, json_out)


def _show_one(one: OneLog, out: Path | None, html: Path | None, json_out: bool) -> None:
    """One log (and ``--compare``): files, tables or JSON, warnings; a damaged log exits 5."""
    result, comparison = one.result, one.comparison
    written = _files(one, out, html)
    if json_out:
        doc = render_analyze.result_to_json(result)
        if comparison is not None:
            doc["comparison"] = comparison_json(comparison)
        typer.echo(json.dumps(doc, indent=2, allow_nan=False))
    else:
        items = render_analyze.text_renderables(result)
        if comparison is not None:
            items.append(comparison_table(comparison))
        print_renderables(items, min_width=render_analyze.TEXT_WIDTH)
    for path in written:
        typer.echo(f"note: wrote {path}", err=True)
    for w in result.warnings:
        typer.echo(f"warning: {w}", err=True)
    if result.damaged:  # the results of the valid part are out; the exit says it was damaged
        what = "truncated" if result.log.truncated else "corrupt"
        raise CorruptLogError(
            f"{one.path}: the log is {what}; the results above cover its valid part"
        )


def _show_many(res: ManyResult, csv: Path | None, parquet: Path | None, json_out: bool) -> None:
    """Many logs: the table on stdout (or JSON records), ``--csv``/``--parquet``, each failed
    log's warning; some failed: exit 12."""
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
        raise LogsFailed(
            f"{res.n_failed} of {res.n_logs} log(s) could not be analysed (see the"
            " warnings above and the table's error column)"
        )


def _files(one: OneLog, out: Path | None, html: Path | None) -> list[Path]:
    """The ``--out DIR`` PNGs and the ``--html FILE`` report; returns the files written
    (matplotlib is imported only for them)."""
    if out is None and html is None:
        return []
    from quadtune.plots.analyze import TITLES, comparison_figure, figures
    from quadtune.plots.files import pngs, write_pngs
    from quadtune.render.report import write_report

    figs = figures(one.result)
    if one.comparison is not None:
        figs["comparison"] = comparison_figure(one.comparison)
    images = pngs(figs)
    written = write_pngs(images, out) if out is not None else []
    if html is not None:
        command_line = " ".join(["quadtune", *(shlex.quote(a) for a in sys.argv[1:])])
        written.append(write_report(one.result, images, html, TITLES, command_line, one.comparison))
    return written
