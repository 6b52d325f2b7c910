"""``quadtune sweep``: many simulations over a grid and Monte Carlo draws, one results table."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, cast

import typer

from quadtune.cli.options import SetOpt
from quadtune.cli.progress import sweep_bar, warm_engine
from quadtune.cli.simulate import show_simulation
from quadtune.commands.sweep import SweepResult, rerun, sweep_spec
from quadtune.commands.sweep import sweep as run_sweep
from quadtune.core.errors import SimulationDiverged
from quadtune.render import print_renderables
from quadtune.render.sweep import summary_json, summary_renderables
from quadtune.sim_output import SimulationOutput


def sweep(
    config: Annotated[Path, typer.Argument(help="Scenario YAML, the base of every run.")],
    grid: Annotated[
        list[str] | None,
        typer.Option(
            "--grid", help="key.path=START:STOP:N or key.path=log:START:STOP:N (repeatable)."
        ),
    ] = None,
    vary: Annotated[
        list[str] | None,
        typer.Option(
            "--vary",
            help="key.path=normal(mu,sigma) | uniform(a,b) | choice(a,b,...) (repeatable).",
        ),
    ] = None,
    n: Annotated[int, typer.Option("-n", help="Monte Carlo draws per grid point.")] = 1,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the draws and run seeds.")] = 0,
    metric: Annotated[
        str, typer.Option("--metric", help="Rank runs by this metric (lower is better).")
    ] = "rms_xy_m",
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Write results.parquet, results.csv, summary.json, plots."),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", help="Dask scheduler tcp://HOST:PORT [default: local]."),
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option(
            "--workers", min=1, help="Local Dask workers; > 1: processes [default: 1, threads]."
        ),
    ] = None,
    chunk: Annotated[
        int | None, typer.Option("--chunk", min=1, help="Runs per task [default: automatic].")
    ] = None,
    rerun_row: Annotated[
        int | None,
        typer.Option("--rerun", help="Fly run ROW through simulate: ULog, metrics.json, plots."),
    ] = None,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the PNG plots.")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
    set_: SetOpt = None,
) -> None:
    """Fly many simulations over a grid and Monte Carlo draws; one results table.

    \b
    Exit codes:
      0   every run flown (a run that diverged is a row of the table, not a failure)
      2   bad option, config, --grid/--vary value or output directory
      8   --rerun ROW: that run diverged (its partial outputs are written)
      21  Dask cluster unreachable, without workers, or lost mid-run
    """
    spec = sweep_spec(config, set_ or (), grid or (), vary or (), n, seed, metric)
    if rerun_row is not None:  # the row shown as simulate shows a run
        try:
            run = rerun(spec, rerun_row, out)
        except SimulationDiverged as exc:
            show_simulation(cast(SimulationOutput, exc.partial), json_out, plots=not no_plots)
            raise
        show_simulation(run, json_out, plots=not no_plots)
        return
    with sweep_bar(enabled=not json_out) as progress:
        result = run_sweep(
            spec,
            out,
            scheduler=scheduler,
            workers=workers,
            chunk_size=chunk,
            progress=progress,
            before_compile=warm_engine,
        )
    files = list(result.files)
    if out is not None and not no_plots:
        files += _plots(result, out)
    if json_out:
        typer.echo(summary_json(result.summary, files))
    else:
        print_renderables(summary_renderables(result.summary, files))


def _plots(result: SweepResult, out: Path) -> list[Path]:
    """The sweep's PNGs in ``out`` (matplotlib is imported only for plots)."""
    from quadtune.plots.sweep import save_all

    return list(save_all(result, out))
