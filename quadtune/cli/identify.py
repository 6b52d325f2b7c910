"""``quadtune identify``: the vehicle model from its flight log."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from quadtune.cli.options import SetOpt
from quadtune.commands.identify import IdentifyOptions, IdentifyResult, identify_and_store
from quadtune.core.errors import NoFlightError
from quadtune.render import identify as render_identify
from quadtune.render import print_renderables
from quadtune.ulog.segments import parse_window


def identify(
    log: Annotated[Path, typer.Argument(help="A PX4 ULog of a flight.")],
    config: Annotated[
        Path | None,
        typer.Option("--config", "-c", help="Scenario YAML: the vehicle's mass (for the drag)."),
    ] = None,
    set_: SetOpt = None,
    window: Annotated[
        str | None,
        typer.Option("--window", help="T0:T1 in seconds since the log start (only this part)."),
    ] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
    write: Annotated[
        Path | None,
        typer.Option("--write", help="Store the identified model in this config (with a backup)."),
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="--write even a read-only (0444) config.")
    ] = False,
    plot: Annotated[
        Path | None,
        typer.Option(
            "--plot", help="Write the lag fit and step response PNGs into this directory."
        ),
    ] = None,
) -> None:
    """Identify the vehicle model from its flight log: hover thrust, lags, drag, motors.

    Each estimate has its 95 % CI and samples, or is null with one line why.

    \b
    Exit codes:
      0  identified (and written with --write)
      2  bad option or config; --write or --plot path refused
      3  the log cannot be read (e.g. it does not exist); --write with nothing identified
      4  not a ULog
      5  truncated or corrupt beyond use
      6  a needed topic is missing
      7  never armed or airborne: nothing to identify (the result is printed first)
    """
    opts = IdentifyOptions(window_s=None if window is None else parse_window(window))
    result = identify_and_store(
        log,
        config,
        tuple(set_ or ()),
        opts,
        plot_dir=plot,
        save_plots=_save_plots,
        write_path=write,
        force=force,
    )
    for w in result.warnings:
        typer.echo(f"warning: {w}", err=True)
    doc = render_identify.identify_json(result)
    if json_out:
        typer.echo(json.dumps(doc, indent=2, allow_nan=False))
    else:
        print_renderables(render_identify.identify_renderables(doc, result))
    if result.written is not None:
        for line in render_identify.written_lines(result.written, str(write)):
            typer.echo(line, err=json_out)
    if not result.flying_s:
        raise NoFlightError(result.hover_thrust.reason or f"{log}: no flight to identify")


def _save_plots(result: IdentifyResult, out_dir: Path) -> list[Path]:
    """``--plot``'s PNGs (matplotlib is imported only for plots)."""
    from quadtune.plots.identify import save_identify_plots

    return save_identify_plots(result, out_dir)
