"""``quadtune design``: gains and limits from a settle time and a speed."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from quadtune.cli.options import SetOpt
from quadtune.cli.progress import warm_engine
from quadtune.commands.design import DesignOptions, run_design
from quadtune.core.errors import InfeasibleDesign
from quadtune.render import print_renderables
from quadtune.render.design import design_json, design_renderables, written_lines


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
    offboard: Annotated[
        bool,
        typer.Option(
            "--offboard",
            help="Design for fly through PX4: the path loop's phase margin through PX4's attitude "
            "loop and the estimate's floor (also when offboard.attitude_time_constant_s is set).",
        ),
    ] = False,
    estimator: Annotated[
        str,
        typer.Option(
            help="The floor's estimate error: ekf2 (PX4 SIH's, as the stand-in flies it) or ideal."
        ),
    ] = "ekf2",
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
    opts = DesignOptions(
        settle_time_s=settle_time,
        speed_m_s=speed,
        verify=verify,
        optimize=optimize,
        write_path=write,
        offboard=offboard,
        estimator=estimator,
    )
    result = run_design(config, tuple(set_ or ()), opts, before_compile=warm_engine)
    if json_out:
        typer.echo(json.dumps(design_json(result), indent=2, allow_nan=False))
    else:
        print_renderables(design_renderables(result))
    for line in written_lines(result):
        typer.echo(f"note: {line}" if json_out else line, err=json_out)
    if not result.feasible:
        raise InfeasibleDesign(f"{result.config}: {result.refusal}")
