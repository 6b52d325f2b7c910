"""``quadtune trim``: preflight torque offsets and hover thrust from a hover log."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from quadtune.cli.options import SetOpt, hover_options
from quadtune.commands.trim import TrimOptions, TrimRun, trim_and_store
from quadtune.render import print_renderables
from quadtune.render import trim as render_trim
from quadtune.ulog.segments import HoverThresholds, parse_window


@hover_options
def trim(
    log: Annotated[Path, typer.Argument(help="A PX4 ULog with a steady hover.")],
    config: Annotated[
        Path | None,
        typer.Option(
            "--config", "-c", help="Scenario YAML: inertia and gains (method A), mixer (B)."
        ),
    ] = None,
    set_: SetOpt = None,
    method: Annotated[
        str | None,
        typer.Option(
            "--method", help="A (structural law, from the attitude error) or B (torque setpoint)."
        ),
    ] = None,
    window: Annotated[
        str | None,
        typer.Option("--window", help="T0:T1 in seconds since the log start (skip detection)."),
    ] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
    plot: Annotated[
        Path | None,
        typer.Option("--plot", help="Save attitude reference vs actual over the window (PNG)."),
    ] = None,
    compare: Annotated[
        Path | None,
        typer.Option(
            "--compare", help="An earlier log (before the trim): plot both windows side by side."
        ),
    ] = None,
    write: Annotated[
        Path | None,
        typer.Option("--write", help="Store the offsets and hover thrust in this config's trim."),
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="--write even a read-only (0444) config.")
    ] = False,
    *,
    hover: HoverThresholds,  # the --max-speed ... --max-spike options
) -> None:
    """Estimate preflight torque offsets and hover thrust from a hover log.

    \b
    Exit codes:
      0  estimated (and written with --write)
      2  bad option or config; --window holds no sample; --write or --plot path refused
      3  the log cannot be read (e.g. it does not exist)
      4  not a ULog
      5  truncated or corrupt beyond use
      6  a needed topic is missing
      7  never armed or airborne, no steady hover, or too few samples in the window
    """
    opts = TrimOptions(
        method=None if method is None else method.upper(),  # type: ignore[arg-type]
        window_s=None if window is None else parse_window(window),
        thresholds=hover,
    )
    run = trim_and_store(
        log,
        config,
        tuple(set_ or ()),
        opts,
        compare_path=compare,
        plot=plot,
        save_plot=_save_plot,
        write_path=write,
        force=force,
    )
    for w in run.result.warnings:
        typer.echo(f"warning: {w}", err=True)
    doc = render_trim.trim_json(run)
    if json_out:
        typer.echo(json.dumps(doc, indent=2, allow_nan=False))
    else:
        print_renderables(render_trim.trim_renderables(doc, run.plot_path))
    if run.written is not None:
        for line in render_trim.written_lines(run.written):
            typer.echo(f"note: {line}" if json_out else line, err=json_out)


def _save_plot(run: TrimRun, path: Path) -> Path:
    """``--plot``'s figure (matplotlib is imported only for plots)."""
    from quadtune.plots.trim import save_trim_plot

    return save_trim_plot(run, path)
