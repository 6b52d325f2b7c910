"""``quadtune simulate``: a scenario through the nonlinear simulator, and how a run is shown."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, cast

import typer

from quadtune.cli.options import SetOpt
from quadtune.cli.progress import simulation_bar, warm_engine
from quadtune.commands.simulate import run_simulation
from quadtune.core.errors import SimulationDiverged
from quadtune.render import print_renderables
from quadtune.render.simulate import simulate_renderables, simulate_warnings
from quadtune.sim_output import SimulationOutput


def simulate(
    config: Annotated[
        Path, typer.Argument(help="Scenario YAML, or a bundled scenario's name (thesis_circle).")
    ],
    out: Annotated[
        Path | None, typer.Option(help="Output directory [default: logs/<config name>/].")
    ] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print metrics.json on stdout.")] = False,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the PNG plots.")] = False,
    set_: SetOpt = None,
    no_limits: Annotated[
        bool,
        typer.Option(
            "--no-limits", help="Run even when the estimate is beyond the memory or time limit."
        ),
    ] = False,
) -> None:
    """Fly the controller in the nonlinear simulator; write a ULog, metrics.json and plots.

    \b
    Exit codes:
      0  the run completed (outputs written)
      2  bad option, config, --set override or output directory
      8  the simulated vehicle diverged (the partial ULog and metrics are written)
    """
    try:
        with simulation_bar(enabled=not json_out) as progress:
            result = run_simulation(
                config,
                out,
                set_ or (),
                progress=progress,
                limits=not no_limits,
                before_compile=warm_engine,
            )
    except SimulationDiverged as exc:  # show the partial run, then exit 8 via the error tree
        show_simulation(cast(SimulationOutput, exc.partial), json_out, plots=not no_plots)
        raise
    show_simulation(result, json_out, plots=not no_plots)


def show_simulation(result: SimulationOutput, json_out: bool, plots: bool) -> None:
    """Plots next to the log, then metrics.json on stdout (``--json``) or the terminal table."""
    if plots:  # matplotlib is imported only for plots
        from quadtune.plots.simulate import save_run

        save_run(result)
    if json_out:
        typer.echo(json.dumps(result.metrics, indent=2, allow_nan=False))
    else:
        items = simulate_renderables(
            result.metrics, result.out_dir, result.overrides, result.overwritten
        )
        print_renderables(items)
    for w in simulate_warnings(result.metrics):
        typer.echo(f"warning: {w}", err=True)
