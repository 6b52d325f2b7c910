"""The ``quadtune`` command line: parse arguments, call one library function, format the result.

Heavy modules (scipy, matplotlib, pandas, pymavlink) are imported inside the commands so that
``quadtune --help`` stays instant. Every error, quadtune's own and typer's usage errors, is
turned into one ``error: ...`` line and its exit code in one place,
:class:`quadtune.cli_group.Commands`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated, Any

import typer

from quadtune.cli_group import (
    Commands,
    MaxRateOpt,
    MaxSpeedOpt,
    MaxSpikeOpt,
    MaxThrustStdOpt,
    MinDurationOpt,
    SetOpt,
    TrimEndsOpt,
    count_progress,
    progress_bar,
    thresholds,
    warm_engine,
)
from quadtune.cli_vehicle import fly, sitl, upload

app = typer.Typer(
    cls=Commands,
    name="quadtune",
    help="Tune a structural-synthesis quadrotor trajectory controller and analyse PX4 flights.",
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # plain click help: "[default: ...]" and <angle> text stay as written
    context_settings={"max_content_width": 100},
)


def _version(value: bool) -> None:
    if value:
        from quadtune import __version__

        typer.echo(f"quadtune {__version__}")
        raise typer.Exit()


def _warm_up(value: bool) -> None:
    if value:
        from quadtune.sim import jitcache

        warm_engine()
        typer.echo(f"the simulator is compiled; numba's cache: {jitcache.cache_location()}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
    warm_up: Annotated[
        bool,
        typer.Option(
            "--warm-up",
            callback=_warm_up,
            is_eager=True,
            help="Compile the simulator now (once per machine, about 25 s), then exit.",
        ),
    ] = False,
) -> None:
    """Tune a structural-synthesis quadrotor trajectory controller and analyse PX4 flights."""


@app.command()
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
    from quadtune.commands.simulate import run_simulation
    from quadtune.core.errors import SimulationDiverged

    try:
        with progress_bar(enabled=not json_out) as progress:
            result = run_simulation(
                config,
                out,
                set_ or (),
                progress=progress,
                limits=not no_limits,
                before_compile=warm_engine,
            )
    except SimulationDiverged as exc:  # show the partial run, then exit 8 via the error tree
        _show_simulation(exc.partial, json_out, plots=not no_plots)
        raise
    _show_simulation(result, json_out, plots=not no_plots)


def _show_simulation(result: Any, json_out: bool, plots: bool) -> None:
    """Plots next to the log, then metrics.json on stdout (``--json``) or the terminal table."""
    import json

    if plots:
        from quadtune.plots.simulate import save_run

        save_run(result)
    from quadtune.render.simulate import simulate_renderables, simulate_warnings

    if json_out:
        typer.echo(json.dumps(result.metrics, indent=2, allow_nan=False))
    else:
        from quadtune.render import print_renderables

        items = simulate_renderables(
            result.metrics, result.out_dir, result.overrides, result.overwritten
        )
        print_renderables(items)
    for w in simulate_warnings(result.metrics):
        typer.echo(f"warning: {w}", err=True)


@app.command()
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
    rerun: Annotated[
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
    from quadtune.commands import sweep as sw
    from quadtune.resources import scenario_path

    spec = sw.SweepSpec(
        config=scenario_path(config),
        overrides=tuple(set_ or ()),
        grid=tuple(sw.parse_grid(g) for g in grid or ()),
        vary=tuple(sw.parse_vary(v) for v in vary or ()),
        draws=n,
        seed=seed,
        metric=metric,
    )
    if rerun is not None:
        _rerun(spec, rerun, out, json_out, not no_plots)
        return
    if scheduler is None:  # a cluster's workers compile (or load) in their own processes
        warm_engine()
    with count_progress(enabled=not json_out) as progress:
        result = sw.sweep(
            spec, out, scheduler=scheduler, workers=workers, chunk_size=chunk, progress=progress
        )
    files = list(result.files)
    if out is not None and not no_plots:
        from quadtune.plots.sweep import save_all

        files += save_all(result, out)
    from quadtune.render.sweep import summary_json, summary_renderables

    if json_out:
        typer.echo(summary_json(result.summary, files))
    else:
        from quadtune.render import print_renderables

        print_renderables(summary_renderables(result.summary, files))


def _rerun(spec, row: int, out: Path | None, json_out: bool, plots: bool) -> None:  # type: ignore[no-untyped-def]
    """``sweep --rerun ROW``: the row's scenario through the simulate path, shown as simulate
    shows a run (a diverged row: its partial run, then exit 8)."""
    from quadtune.commands.simulate import default_out_dir
    from quadtune.commands.sweep import rerun
    from quadtune.core.errors import SimulationDiverged

    where = (out if out is not None else default_out_dir(spec.config) / "sweep") / f"run_{row}"
    try:
        result = rerun(spec, row, where)
    except SimulationDiverged as exc:
        _show_simulation(exc.partial, json_out, plots)
        raise
    _show_simulation(result, json_out, plots)


@app.command()
def design(
    config: Annotated[
        Path, typer.Argument(help="Scenario YAML, or a bundled scenario's name (thesis_circle).")
    ],
    settle_time: Annotated[
        float | None,
        typer.Option(
            "--settle-time", min=0.0, help="Settle time of the path and altitude errors, s."
        ),
    ] = None,
    speed: Annotated[
        float | None,
        typer.Option("--speed", min=0.0, help="Reference speed v_ref, m/s [default: config's]."),
    ] = None,
    write: Annotated[
        Path | None,
        typer.Option("--write", help="Store the gains in this config (comments kept, backup)."),
    ] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
    verify: Annotated[
        bool, typer.Option("--verify", help="Simulate the result: predicted vs simulated.")
    ] = False,
    optimize: Annotated[
        bool,
        typer.Option("--optimize", help="Refine the poles over short simulated flights (scipy)."),
    ] = False,
    set_: SetOpt = None,
) -> None:
    """Gains and limits from a settle time and a speed; the speed envelope of the curve.

    \b
    Exit codes:
      0   feasible (and written with --write)
      2   bad option or config; --write path refused
      20  infeasible request, refused: the binding constraint and the largest feasible
          value are printed (also with --json)
    """
    import json

    from quadtune.commands.design import DesignOptions, run_design
    from quadtune.core.errors import InfeasibleDesign
    from quadtune.render.design import design_json, design_renderables, written_lines

    opts = DesignOptions(
        settle_time_s=settle_time,
        speed_m_s=speed,
        verify=verify,
        optimize=optimize,
        write_path=write,
    )
    if verify or optimize:
        warm_engine()
    result = run_design(config, tuple(set_ or ()), opts)
    if json_out:
        typer.echo(json.dumps(design_json(result), indent=2, allow_nan=False))
    else:
        from quadtune.render import print_renderables

        print_renderables(design_renderables(result))
    for line in written_lines(result):
        typer.echo(f"note: {line}" if json_out else line, err=json_out)
    if not result.feasible:
        raise InfeasibleDesign(f"{result.config}: {result.refusal}")


@app.command()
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
    max_speed: MaxSpeedOpt = 0.3,
    max_rate: MaxRateOpt = 20.0,
    max_thrust_std: MaxThrustStdOpt = 0.03,
    min_duration: MinDurationOpt = 5.0,
    trim_ends: TrimEndsOpt = 1.0,
    max_spike: MaxSpikeOpt = 0.5,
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
    import json

    from quadtune.commands.trim import TrimOptions, store_trim, trim_log
    from quadtune.core.errors import ConfigError
    from quadtune.render import trim as render_trim
    from quadtune.ulog.segments import parse_window

    if compare is not None and plot is None:
        raise ConfigError(f"--compare {compare} needs --plot FILE.png to draw the comparison")
    if plot is not None:  # output paths are checked before the work
        from quadtune.plots.trim import plot_path

        plot = plot_path(plot)
    if write is not None:
        from quadtune.configedit import check_config_writable

        check_config_writable(write, force=force)
    opts = TrimOptions(
        method=None if method is None else method.upper(),  # type: ignore[arg-type]
        window_s=None if window is None else parse_window(window),
        thresholds=thresholds(
            max_speed, max_rate, max_thrust_std, min_duration, trim_ends, max_spike
        ),
    )
    run = trim_log(
        log,
        config,
        tuple(set_ or ()),
        opts,
        write_path=write,
        compare_path=compare,
    )
    if plot is not None:  # the plot is saved before the config is touched
        from quadtune.plots.trim import save_trim_plot

        plot = save_trim_plot(run, plot)
    if write is not None:
        run = store_trim(run, write, plot, force=force)
    elif plot is not None:
        run = dataclasses.replace(run, plot_path=plot)
    for w in run.result.warnings:
        typer.echo(f"warning: {w}", err=True)
    doc = render_trim.trim_json(run)
    if json_out:
        typer.echo(json.dumps(doc, indent=2, allow_nan=False))
    else:
        from quadtune.render import print_renderables

        print_renderables(render_trim.trim_renderables(doc, run.plot_path))
    if run.written is not None:
        for line in render_trim.written_lines(run.written):
            typer.echo(f"note: {line}" if json_out else line, err=json_out)


@app.command()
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
    import json

    from quadtune.commands.identify import IdentifyOptions, identify_log, store_model
    from quadtune.core.errors import NoFlightError
    from quadtune.render import identify as render_identify
    from quadtune.ulog.segments import parse_window

    if plot is not None:  # output paths are checked before the work
        from quadtune.plots.identify import check_plot_dir

        check_plot_dir(plot)
    if write is not None:
        from quadtune.configedit import check_config_writable

        check_config_writable(write, force=force)
    opts = IdentifyOptions(window_s=None if window is None else parse_window(window))
    result = identify_log(log, config if config is not None else write, tuple(set_ or ()), opts)
    if plot is not None:
        from quadtune.plots.identify import save_identify_plots

        result = dataclasses.replace(result, plot_paths=tuple(save_identify_plots(result, plot)))
    if write is not None and result.flying_s:
        result = store_model(result, write, force=force)
    for w in result.warnings:
        typer.echo(f"warning: {w}", err=True)
    doc = render_identify.identify_json(result)
    if json_out:
        typer.echo(json.dumps(doc, indent=2, allow_nan=False))
    else:
        from quadtune.render import print_renderables

        print_renderables(render_identify.identify_renderables(doc, result))
    if result.written is not None:
        for line in render_identify.written_lines(result.written, str(write)):
            typer.echo(line, err=json_out)
    if not result.flying_s:
        raise NoFlightError(result.hover_thrust.reason or f"{log}: no flight to identify")


@app.command()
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
    max_speed: MaxSpeedOpt = 0.3,
    max_rate: MaxRateOpt = 20.0,
    max_thrust_std: MaxThrustStdOpt = 0.03,
    min_duration: MinDurationOpt = 5.0,
    trim_ends: TrimEndsOpt = 1.0,
    max_spike: MaxSpikeOpt = 0.5,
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
    from quadtune.analysis.flown import FlownOptions
    from quadtune.analysis.result import AnalyzeOptions
    from quadtune.ulog.segments import parse_window

    opts = AnalyzeOptions(
        config=config,
        overrides=tuple(set_ or ()),
        window_s=None if window is None else parse_window(window),
        hover=thresholds(max_speed, max_rate, max_thrust_std, min_duration, trim_ends, max_spike),
        flown=FlownOptions(band_m=band, hold_s=hold),
    )
    from quadtune.cli_analyze import analyze_many, analyze_one, check_outputs, review_fetcher

    check_outputs(out, html, csv, parquet)
    fetch = review_fetcher(review_url, cache_dir, quiet=json_out)
    paths = [fetch(x) for x in logs]
    many = len(paths) > 1 or paths[0].is_dir() or csv is not None or parquet is not None
    if many or scheduler is not None:
        analyze_many(paths, opts, compare, out, html, csv, parquet, jobs, json_out, scheduler)
    else:
        other = None if compare is None else fetch(compare)
        analyze_one(paths[0], opts, other, out, html, json_out)


# upload, fly and sitl live in cli_vehicle; registered here, after analyze, as before
for _command in (upload, fly, sitl):
    app.command()(_command)


def main() -> None:
    """Console-script entry point; every error becomes one line in :class:`Commands`."""
    app()


if __name__ == "__main__":
    main()
