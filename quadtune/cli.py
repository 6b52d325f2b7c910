"""The ``quadtune`` command line: parse arguments, call one library function, format the result.

Heavy modules (scipy, matplotlib, pandas, pymavlink) are imported inside the commands so that
``quadtune --help`` stays instant. Every :class:`~quadtune.core.errors.QuadtuneError` is turned
into one ``error: ...`` line and the error's exit code, in :func:`main` only.
"""

from __future__ import annotations

import dataclasses
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from typer.core import TyperGroup

from quadtune.core.errors import QuadtuneError

if TYPE_CHECKING:
    from quadtune.commands.analyze import AnalysisResult
    from quadtune.ulog.segments import HoverThresholds


#: click's usage error as typer bundles it (the base of typer.BadParameter).
_UsageError: type[Exception] = next(
    c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError"
)


class _Commands(TyperGroup):
    """The command group: the one place where quadtune errors become ``error: ...`` lines."""

    def invoke(self, ctx: typer.Context) -> object:  # type: ignore[override]  # click's Context
        import warnings

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("default")
            try:
                result = super().invoke(ctx)
            except _UsageError as exc:  # a bad option or argument: one line, exit 2
                _echo_warnings(caught)
                typer.echo(f"error: {exc.format_message()}", err=True)  # type: ignore[attr-defined]
                ctx.exit(exc.exit_code)  # type: ignore[attr-defined]
            except QuadtuneError as exc:
                _echo_warnings(caught)
                typer.echo(f"error: {exc}", err=True)
                ctx.exit(exc.exit_code)
            except BaseException:
                _echo_warnings(caught)
                raise
        _echo_warnings(caught)
        return result


def _echo_warnings(caught: list[warnings.WarningMessage] | None) -> None:
    """A Python warning that escaped a library (a defect): one ``warning: internal:`` line each."""
    for w in caught or ():
        first = (str(w.message).strip().splitlines() or [""])[0]
        typer.echo(f"warning: internal: {first}", err=True)


app = typer.Typer(
    cls=_Commands,
    name="quadtune",
    help="Tune a structural-synthesis quadrotor trajectory controller and analyse PX4 flights.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        from quadtune import __version__

        typer.echo(f"quadtune {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
) -> None:
    """Tune a structural-synthesis quadrotor trajectory controller and analyse PX4 flights."""


MaxSpeedOpt = Annotated[float, typer.Option("--max-speed", help="Hover: max speed |v|, m/s.")]
MaxRateOpt = Annotated[
    float, typer.Option("--max-rate", help="Hover: max body rate |omega|, deg/s.")
]
MaxThrustStdOpt = Annotated[
    float, typer.Option("--max-thrust-std", help="Hover: max rolling std of the thrust.")
]
MinDurationOpt = Annotated[
    float, typer.Option("--min-duration", help="Hover: min duration after trimming, s.")
]
TrimEndsOpt = Annotated[
    float, typer.Option("--trim-ends", help="Hover: seconds cut at each end (transients).")
]


def _thresholds(
    max_speed: float, max_rate: float, max_thrust_std: float, min_duration: float, trim_ends: float
) -> HoverThresholds:
    """The hover-detection thresholds from the shared command-line options."""
    from quadtune.ulog.segments import HoverThresholds

    return HoverThresholds(
        max_speed_m_s=max_speed,
        max_rate_deg_s=max_rate,
        max_thrust_std=max_thrust_std,
        min_duration_s=min_duration,
        trim_s=trim_ends,
    )


SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", help="Override a config value: key.path=value (repeatable)."),
]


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
    """Fly the controller in the nonlinear simulator; write a ULog, metrics.json and plots."""
    from quadtune.commands.simulate import run_simulation
    from quadtune.core.errors import SimulationDiverged

    try:
        with _progress(enabled=not json_out) as progress:
            result = run_simulation(
                config, out, set_ or (), progress=progress, limits=not no_limits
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
    if json_out:
        typer.echo(json.dumps(result.metrics, indent=2, allow_nan=False))
    else:
        from quadtune.render import print_renderables
        from quadtune.render.simulate import simulate_renderables

        print_renderables(simulate_renderables(result.metrics, result.out_dir))


def _progress(enabled: bool):  # type: ignore[no-untyped-def]
    """A rich progress bar for runs over about a second (none for --json or non-TTY)."""
    import contextlib
    import time

    if not enabled or not sys.stderr.isatty():
        return contextlib.nullcontext(None)
    from rich.progress import Progress

    @contextlib.contextmanager
    def bar():  # type: ignore[no-untyped-def]
        start = time.perf_counter()
        with Progress(transient=True, disable=False) as prog:
            task = prog.add_task("simulating", total=1.0, visible=False)

            def update(frac: float) -> None:
                if time.perf_counter() - start > 1.0:
                    prog.update(task, completed=frac, visible=True)

            yield update

    return bar()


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
    max_speed: MaxSpeedOpt = 0.3,
    max_rate: MaxRateOpt = 20.0,
    max_thrust_std: MaxThrustStdOpt = 0.03,
    min_duration: MinDurationOpt = 5.0,
    trim_ends: TrimEndsOpt = 1.0,
) -> None:
    """Estimate preflight torque offsets and hover thrust from a hover log."""
    import json

    from quadtune.commands.trim import TrimOptions, store_trim, trim_log
    from quadtune.core.errors import ConfigError
    from quadtune.fileio import check_writable
    from quadtune.render import trim as render_trim
    from quadtune.ulog.segments import parse_window

    if compare is not None and plot is None:
        raise ConfigError(f"--compare {compare} needs --plot FILE.png to draw the comparison")
    if plot is not None:
        check_writable(plot, "--plot image", ConfigError)
    opts = TrimOptions(
        method=None if method is None else method.upper(),  # type: ignore[arg-type]
        window_s=None if window is None else parse_window(window),
        thresholds=_thresholds(max_speed, max_rate, max_thrust_std, min_duration, trim_ends),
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

        save_trim_plot(run, plot)
    if write is not None:
        run = store_trim(run, write, plot)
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
            typer.echo(line, err=json_out)


@app.command()
def analyze(
    log: Annotated[Path, typer.Argument(help="A PX4 ULog.")],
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
    max_speed: MaxSpeedOpt = 0.3,
    max_rate: MaxRateOpt = 20.0,
    max_thrust_std: MaxThrustStdOpt = 0.03,
    min_duration: MinDurationOpt = 5.0,
    trim_ends: TrimEndsOpt = 1.0,
) -> None:
    """Compare a PX4 ULog's commanded and flown trajectory, attitude and hover static error.

    Exit codes: 0 ok; 2 bad option or config; 3 unreadable log; 4 not a ULog; 5 truncated or
    corrupt (results of the valid part are still printed when there are any); 6 a needed topic
    is missing; 7 never armed or never airborne.
    """
    import json

    from quadtune.commands.analyze import AnalyzeOptions, analyze_log
    from quadtune.core.errors import ConfigError, CorruptLogError
    from quadtune.fileio import check_writable
    from quadtune.render import analyze as render_analyze
    from quadtune.render import print_renderables
    from quadtune.ulog.segments import parse_window

    if out is not None:
        check_writable(out, "--out directory", ConfigError, directory=True)
    if html is not None:
        check_writable(html, "--html report", ConfigError)
    opts = AnalyzeOptions(
        config=config,
        overrides=tuple(set_ or ()),
        window_s=None if window is None else parse_window(window),
        hover=_thresholds(max_speed, max_rate, max_thrust_std, min_duration, trim_ends),
    )
    result = analyze_log(log, opts)
    written = _analyze_files(result, out, html)
    if json_out:
        doc = render_analyze.result_to_json(result)
        typer.echo(json.dumps(doc, indent=2, allow_nan=False))
    else:
        items = render_analyze.text_renderables(result)
        print_renderables(items, min_width=render_analyze.TEXT_WIDTH)
    for path in written:
        typer.echo(f"wrote {path}", err=True)
    for w in result.warnings:
        typer.echo(f"warning: {w}", err=True)
    if result.damaged:  # the results of the valid part are out; the exit says it was damaged
        what = "truncated" if result.log.truncated else "corrupt"
        raise CorruptLogError(f"{log}: the log is {what}; the results above cover its valid part")


def _analyze_files(result: AnalysisResult, out: Path | None, html: Path | None) -> list[Path]:
    """The ``--out DIR`` PNGs and the ``--html FILE`` report; returns the files written."""
    if out is None and html is None:
        return []
    from quadtune.plots.analyze import figures
    from quadtune.plots.files import pngs, write_pngs
    from quadtune.render.analyze import write_html

    images = pngs(figures(result))
    written = write_pngs(images, out) if out is not None else []
    if html is not None:
        written.append(write_html(result, images, html))
    return written


@app.command()
def upload(
    config: Annotated[
        Path | None,
        typer.Argument(help="Scenario YAML whose gains and trims to push (omit with --restore)."),
    ] = None,
    connect: Annotated[
        str | None,
        typer.Option(
            "--connect",
            help="pymavlink URL: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, /dev/ttyX,BAUD.",
        ),
    ] = None,
    map_file: Annotated[
        Path | None,
        typer.Option("--map", help="Parameter map YAML (default: the bundled px4_params.yaml)."),
    ] = None,
    dry_run: Annotated[
        bool, typer.Option("--dry-run", help="Fetch and show the diff; write nothing.")
    ] = False,
    yes: Annotated[bool, typer.Option("--yes", "-y", help="Do not ask for confirmation.")] = False,
    backup: Annotated[
        Path | None,
        typer.Option(
            "--backup", help="Backup .params path (default: next to CONFIG, timestamped)."
        ),
    ] = None,
    allow_armed: Annotated[
        bool, typer.Option("--allow-armed", help="Write even if the vehicle is armed.")
    ] = False,
    no_rollback: Annotated[
        bool,
        typer.Option("--no-rollback", help="On a failure partway, leave what was written."),
    ] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
    export: Annotated[
        Path | None,
        typer.Option("--export", help="Write the values to upload as a QGC .params file."),
    ] = None,
    restore: Annotated[
        Path | None,
        typer.Option("--restore", help="Put a QGC .params backup back on the vehicle."),
    ] = None,
    timeout: Annotated[
        float,
        typer.Option(
            "--timeout", min=0.05, help="Seconds to wait for each answer (heartbeat: >= 1.5 s)."
        ),
    ] = 5.0,
    set_: SetOpt = None,
) -> None:
    """Push gains and trims to the vehicle as MAVLink parameters (backup, verify, rollback)."""
    import json

    from quadtune.commands import upload as up
    from quadtune.core.errors import ConfigError
    from quadtune.mavlink.parammap import Change
    from quadtune.render import upload as render_up

    def say(msg: str) -> None:
        typer.echo(msg, err=True)

    def show_changes(changes: list[Change]) -> None:
        for line in render_up.format_changes(changes):
            typer.echo(line, err=json_out)

    def confirm(changes: list[Change]) -> bool:
        if not json_out:
            show_changes(changes)
        return yes or typer.confirm(f"write {len(changes)} parameter(s)?", err=True)

    opts = up.UploadOptions(
        dry_run=dry_run,
        allow_armed=allow_armed,
        no_rollback=no_rollback,
        backup_path=backup,
        export_path=export,
        timeout_s=timeout,
    )
    if restore is not None:
        if config is not None:
            raise ConfigError(f"give either CONFIG ({config}) or --restore ({restore}), not both")
        if connect is None:
            raise ConfigError(f"--restore {restore} needs --connect URL")
        res = up.restore(restore, connect, options=opts, confirm=confirm, on_event=say)
    elif config is None:
        raise ConfigError("upload needs CONFIG (a scenario YAML) or --restore BACKUP")
    else:
        res = up.upload_config(
            config,
            connect,
            map_path=map_file,
            overrides=tuple(set_ or ()),
            options=opts,
            confirm=confirm,
            on_event=say,
        )
    if json_out:
        typer.echo(json.dumps(render_up.upload_json(res), indent=2))
    else:
        if dry_run or not res.written:
            show_changes(res.changes)
        for line in render_up.format_summary(res):
            typer.echo(line)
    if res.error is not None:
        raise res.error
    if res.cancelled:
        typer.echo("cancelled: nothing written", err=True)
        raise typer.Exit(1)


def main() -> None:
    """Console-script entry point; usage errors are typer's, quadtune errors :class:`_Commands`'."""
    app()


if __name__ == "__main__":
    main()
