"""``quadtune sitl``: the simulator as a PX4 SITL stand-in on MAVLink."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from quadtune.cli.options import SetOpt
from quadtune.commands import sitl as cmd
from quadtune.core.errors import SimulationDiverged
from quadtune.render import sitl as render_sitl


def sitl(
    config: Annotated[
        Path, typer.Argument(help="Scenario YAML, or a bundled scenario's name (sih_circle).")
    ],
    out: Annotated[Path, typer.Option(help="Directory for the flight's ULog.")] = Path("logs/sitl"),
    speed: Annotated[float, typer.Option(help="Simulated seconds per wall second.")] = 1.0,
    duration: Annotated[
        float | None, typer.Option(help="Stop after this many simulated seconds.")
    ] = None,
    set_: SetOpt = None,
    instance: Annotated[
        int,
        typer.Option(
            "-i",
            "--instance",
            min=0,
            max=255,
            help="PX4 SITL instance N: sends to 14540+N (off-board), 14550+N (GCS) and "
            "19410+N (ground truth); binds 14580+N and 18570+N.",
        ),
    ] = 0,  # fmt: skip
    offboard_port: Annotated[
        int | None, typer.Option(help="Off-board link's remote port (run-sih's --offboard-port).")
    ] = None,
    gcs_port: Annotated[
        int | None, typer.Option(help="GCS link's remote port (run-sih's --gcs-port).")
    ] = None,
    truth_port: Annotated[
        int | None, typer.Option(help="Where SIH's ground truth goes (HIL_STATE_QUATERNION).")
    ] = None,
    offboard_remote: Annotated[
        str | None, typer.Option(help="Where the off-board link sends, HOST:PORT.")
    ] = None,
    offboard_local: Annotated[
        str | None, typer.Option(help="The off-board link's own HOST:PORT (0: any free port).")
    ] = None,
    gcs_remote: Annotated[
        str | None, typer.Option(help="Where the ground-station link sends, HOST:PORT.")
    ] = None,
    gcs_local: Annotated[str | None, typer.Option(help="The GCS link's own HOST:PORT.")] = None,
    setup: Annotated[
        str,
        typer.Option(
            help="run-sih (default EKF2: HOLD refused in flight) or stock (run-sih --stock)."
        ),
    ] = "run-sih",
    estimator: Annotated[
        str, typer.Option(help="ekf2 (SIH-like estimate error) or ideal (estimate = truth).")
    ] = "ekf2",
    seed: Annotated[int, typer.Option(help="Seed of the estimate's error.")] = 0,
    manual_control: Annotated[
        bool,
        typer.Option(
            help="An RC is present (POSCTL/ALTCTL in flight if COM_RC_IN_MODE admits RC)."
        ),
    ] = False,
    takeover_at: Annotated[
        float | None, typer.Option(help="Pilot takeover: switch to POSCTL at this time, s.")
    ] = None,
    drop_position: Annotated[
        list[str] | None,
        typer.Option(help="T0:T1 (s): send no LOCAL_POSITION_NED/ODOMETRY then. Repeatable."),
    ] = None,
    latency_ms: Annotated[
        float, typer.Option(help="Hold every datagram, in and out, this long.")
    ] = 0.0,
    odometry_hz: Annotated[
        float, typer.Option(help="ODOMETRY rate on the off-board link (0: off).")
    ] = 0.0,
    json_out: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
) -> None:
    """Run the simulator as a PX4 SITL stand-in on MAVLink until Ctrl-C/SIGTERM; write a ULog.

    \b
    Exit codes:
      0  stopped by SIGINT/SIGTERM or --duration (ULog written)
      2  bad option, config or output directory
      3  the ULog could not be written
      8  the simulated vehicle diverged (ULog written)
      9  a UDP port cannot be bound
    """
    ports = cmd.instance_ports(
        instance,
        offboard_port=offboard_port,
        gcs_port=gcs_port,
        truth_port=truth_port,
        offboard_local=offboard_local,
        offboard_remote=offboard_remote,
        gcs_local=gcs_local,
        gcs_remote=gcs_remote,
    )
    opts = cmd.SitlOptions(
        out_dir=out,
        speed=speed,
        duration_s=duration,
        **ports,
        setup=setup,
        estimator=estimator,
        seed=seed,
        manual_control=manual_control,
        takeover_at_s=takeover_at,
        drop_position_s=cmd.parse_window_list(drop_position or [], "--drop-position"),
        latency_s=latency_ms / 1000.0,
        odometry_hz=odometry_hz,
    )

    def say(msg: str) -> None:
        typer.echo(f"note: sitl: {msg}", err=True)

    res = cmd.run_sitl_until_signal(config, tuple(set_ or ()), opts, say)
    if json_out:
        typer.echo(json.dumps(render_sitl.sitl_json(res), indent=2, allow_nan=False))
    say(render_sitl.summary_line(res))
    if res.diverged:
        raise SimulationDiverged(f"{config}: simulated vehicle diverged {res.diverged}", res)
