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
    config: Annotated[Path, typer.Argument(help="Scenario YAML whose gains and trims to push.")],
) -> None:
    """Push gains and trims to the vehicle as MAVLink parameters."""
    typer.echo("upload: not yet available", err=True)
    raise typer.Exit(1)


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
