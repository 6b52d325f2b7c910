"""The ``quadtune`` command line: parse arguments, call one library function, format the result.

Heavy modules (scipy, matplotlib, pandas, pymavlink) are imported inside the commands so that
``quadtune --help`` stays instant. Every :class:`~quadtune.core.errors.QuadtuneError` is turned
into one ``error: ...`` line and the error's exit code, in :func:`main` only.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from quadtune.core.errors import QuadtuneError

app = typer.Typer(
    name="quadtune",
    help="Tune a structural-synthesis quadrotor trajectory controller and analyse PX4 flights.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", help="Override a config value: key.path=value (repeatable)."),
]


@app.command()
def simulate(
    config: Annotated[Path, typer.Argument(help="Scenario YAML, e.g. configs/thesis_circle.yaml.")],
    out: Annotated[
        Path | None, typer.Option(help="Output directory [default: logs/<config name>/].")
    ] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print metrics.json on stdout.")] = False,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the PNG plots.")] = False,
    set_: SetOpt = None,
) -> None:
    """Fly the controller in the nonlinear simulator; write a ULog, metrics.json and plots."""
    typer.echo("simulate: not yet available", err=True)
    raise typer.Exit(1)


@app.command()
def trim(
    log: Annotated[Path, typer.Argument(help="A PX4 ULog with a steady hover.")],
) -> None:
    """Estimate preflight torque offsets and hover thrust from a hover log."""
    typer.echo("trim: not yet available", err=True)
    raise typer.Exit(1)


@app.command()
def analyze(
    log: Annotated[Path, typer.Argument(help="A PX4 ULog.")],
) -> None:
    """Compare a PX4 ULog's commanded and flown trajectory."""
    typer.echo("analyze: not yet available", err=True)
    raise typer.Exit(1)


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
        typer.Option("--map", help="Parameter map YAML (default: configs/px4_params.yaml)."),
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
        float, typer.Option("--timeout", min=0.05, help="Seconds to wait for each answer.")
    ] = 5.0,
    set_: SetOpt = None,
) -> None:
    """Push gains and trims to the vehicle as MAVLink parameters (backup, verify, rollback)."""
    import json

    from quadtune.core.errors import ConfigError
    from quadtune.mavlink import upload as up

    def say(msg: str) -> None:
        typer.echo(msg, err=True)

    def show_changes(changes: list[up.Change]) -> None:
        for line in up.format_changes(changes):
            typer.echo(line, err=json_out)

    def confirm(changes: list[up.Change]) -> bool:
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
        typer.echo(json.dumps(res.to_json(), indent=2))
    else:
        if dry_run or not res.written:
            show_changes(res.changes)
        for line in up.format_summary(res):
            typer.echo(line)
    if res.error is not None:
        raise res.error


def main() -> None:
    """Console-script entry point: run the app and turn quadtune errors into one line."""
    try:
        rc = app(standalone_mode=False)
        if isinstance(rc, int) and rc != 0:
            sys.exit(rc)
    except QuadtuneError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(exc.exit_code)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort:
        typer.echo("aborted", err=True)
        sys.exit(130)
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)
    except Exception as exc:  # click usage errors
        import click

        if isinstance(exc, click.ClickException):
            exc.show()
            sys.exit(exc.exit_code)
        raise


if __name__ == "__main__":
    main()
