"""``quadtune fly``: the law on PX4 in OFFBOARD mode, serving TRJ_* live."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from quadtune.cli.options import SetOpt
from quadtune.commands.fly import fly as run_fly
from quadtune.offboard.flight import FlyOptions
from quadtune.render.fly import fly_json, fly_text


def fly(
    config: Annotated[Path, typer.Argument(help="Scenario YAML, e.g. configs/thesis_circle.yaml.")],
    connect: Annotated[
        str,
        typer.Option(
            "--connect",
            help="pymavlink URL of PX4's off-board link, e.g. udpin:127.0.0.1:14540.",
        ),
    ],
    takeoff: Annotated[
        float | None,
        typer.Option("--takeoff", help="Arm, climb to HEIGHT m, hold, then engage (simulators)."),
    ] = None,
    i_know: Annotated[
        bool,
        typer.Option(
            "--i-know-this-is-real", help="Allow --takeoff on a vehicle that is not simulated."
        ),
    ] = False,
    wait_for_pilot: Annotated[
        bool,
        typer.Option(
            "--wait-for-pilot", help="Stream setpoints; engage when the pilot selects OFFBOARD."
        ),
    ] = False,
    duration: Annotated[
        float | None, typer.Option("--duration", help="Stop (HOLD) after this many engaged s.")
    ] = None,
    land: Annotated[
        bool,
        typer.Option(
            "--land", help="After the hand-over, land and wait for disarm (not on a mode change)."
        ),
    ] = False,
    on_stop: Annotated[
        str,
        typer.Option(
            "--on-stop",
            help="Hand-over on a stop: hold (HOLD, else AUTO_LAND if PX4 refuses HOLD), land "
            "(AUTO_LAND), or none (stop streaming; PX4's off-board-loss failsafe decides).",
        ),
    ] = "hold",
    baseline: Annotated[
        str,
        typer.Option(
            "--baseline", help="law (default) or px4-position: PX4's own position control."
        ),
    ] = "law",
    ulog: Annotated[
        Path | None,
        typer.Option("--ulog", help="fly's own ULog [default: logs/<config name>/fly-<UTC>.ulg]."),
    ] = None,
    map_file: Annotated[
        Path | None,
        typer.Option(
            "--map", help="Parameter map YAML served live (default: configs/px4_params.yaml)."
        ),
    ] = None,
    serve: Annotated[
        str | None,
        typer.Option("--serve", help="Also serve TRJ_* on this URL (e.g. udpin:127.0.0.1:14560)."),
    ] = None,
    timeout: Annotated[
        float, typer.Option("--timeout", min=0.1, help="Seconds to wait for the first heartbeat.")
    ] = 10.0,
    json_out: Annotated[
        bool, typer.Option("--json", help="Print one JSON document at the end.")
    ] = False,
    set_: SetOpt = None,
) -> None:
    """Fly the law on PX4 in OFFBOARD mode (SET_ATTITUDE_TARGET), serving TRJ_* live.

    Every stop is printed with its time and reason.

    \b
    Exit codes:
      0    --duration reached
      2    bad option or config
      9    link error;  10 no heartbeat;  11 the vehicle refuses
      12   mode change (pilot, ground station or failsafe): fly stops at once
      13   position stream lost;  14 estimate invalid;  15 outside the fence
      16   tilt or thrust limit held too long;  17 engaging failed
      130  interrupted (SIGINT/SIGTERM)
    """
    opts = FlyOptions(
        takeoff_m=takeoff,
        duration_s=duration,
        wait_for_pilot=wait_for_pilot,
        i_know_real=i_know,
        land=land,
        on_stop=on_stop,  # type: ignore[arg-type]  # checked by FlyOptions
        baseline=baseline,  # type: ignore[arg-type]
        ulog_path=ulog,
        connect_timeout_s=timeout,
        map_path=map_file,
        serve_url=serve,
    )

    def say(line: str, level: int) -> None:  # syslog levels: 4 and below warn
        typer.echo(f"{'warning' if level <= 4 else 'note'}: {line}", err=True)

    res = run_fly(config, connect, opts, tuple(set_ or ()), on_event=say)
    if json_out:
        typer.echo(json.dumps(fly_json(res), indent=2))
    else:
        for line in fly_text(res):
            typer.echo(line)
    if res.exit_code:
        raise typer.Exit(res.exit_code)
