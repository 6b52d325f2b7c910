"""The commands that talk to a vehicle or stand in for one: ``upload``, ``fly`` and ``sitl``.

Plain functions with typer signatures; :mod:`quadtune.cli` registers them on the app, in the
same order as before, so ``quadtune --help`` is unchanged.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from quadtune.cli_group import (
    SetOpt,
    ask_yes_no,
)


def upload(
    config: Annotated[
        Path | None,
        typer.Argument(help="Scenario YAML whose gains and trims to push (omit with --restore)."),
    ] = None,
    connect: Annotated[
        str | None,
        typer.Option(
            "--connect",
            help="pymavlink URL: udpin:0.0.0.0:14550 for PX4 (SITL or a telemetry radio's "
            "UDP bridge), udpout:HOST:PORT, tcp:HOST:PORT, /dev/ttyX,BAUD.",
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
        str | None,
        typer.Option(
            "--backup",
            help="Backup .params FILE (default: next to CONFIG, timestamped), or 'all' to back "
            "up every parameter of the vehicle at the default path.",
        ),
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="Let --backup FILE replace an existing file.")
    ] = False,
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
        typer.Option(
            "--export",
            help="Write the values to upload as a QGC .params file (offline, or with --dry-run).",
        ),
    ] = None,
    restore: Annotated[
        Path | None,
        typer.Option("--restore", help="Put a QGC .params backup back on the vehicle."),
    ] = None,
    timeout: Annotated[
        float,
        typer.Option(
            "--timeout", help="Seconds to wait for each answer, 0.05..600 (heartbeat: >= 1.5 s)."
        ),
    ] = 5.0,
    component: Annotated[
        int | None,
        typer.Option(
            "--component",
            min=1,
            max=255,
            help="Target this MAVLink component instead of the autopilot (191: quadtune fly).",
        ),
    ] = None,
    set_: SetOpt = None,
) -> None:
    """Push gains and trims to the vehicle as MAVLink parameters (backup, verify, rollback).

    \b
    Exit codes:
      0   uploaded and verified, nothing to change, or a dry run / export
      1   declined at the prompt: nothing written
      2   bad option, config, map, value or .params file
      9   link error (cannot open the URL)
      10  timeout: no heartbeat, or the vehicle stopped answering
      11  the vehicle refuses: armed, missing names, type mismatch, value read back different
    """
    import json

    from quadtune.commands import upload as up
    from quadtune.core.errors import ConfigError
    from quadtune.mavlink.parammap import Change
    from quadtune.render import upload as render_up

    def say(msg: str) -> None:
        typer.echo(f"note: {msg}", err=True)

    def show_changes(changes: list[Change]) -> None:
        for line in render_up.format_changes(changes):
            typer.echo(line if not json_out else f"note: {line.strip()}", err=json_out)

    def ask(changes: list[Change]) -> bool:
        if not json_out:
            show_changes(changes)
        return ask_yes_no(f"write {len(changes)} parameter(s)?")

    confirm = None if yes else ask  # no prompt: no wait for a heartbeat after it either
    opts = up.UploadOptions(
        dry_run=dry_run,
        allow_armed=allow_armed,
        no_rollback=no_rollback,
        backup_path=None if backup in (None, "all") else Path(backup),
        backup_all=backup == "all",
        force=force,
        export_path=export,
        timeout_s=timeout,
        component=component,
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
        typer.echo(json.dumps(render_up.upload_json(res), indent=2, allow_nan=False))
    else:
        if res.target is not None and (dry_run or yes or not res.written):
            show_changes(res.changes)
        for line in render_up.format_summary(res):
            typer.echo(line)
    if res.error is not None:
        raise res.error
    if res.cancelled:
        typer.echo("error: cancelled at the prompt: nothing written", err=True)
        raise typer.Exit(1)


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
    import json

    from quadtune.commands.fly import fly as run
    from quadtune.core.errors import ConfigError
    from quadtune.offboard.flight import FlyOptions
    from quadtune.render.fly import fly_json, fly_text

    if baseline not in ("law", "px4-position"):
        raise ConfigError(f"--baseline: expected law or px4-position, got {baseline!r}")
    if on_stop not in ("hold", "land", "none"):
        raise ConfigError(f"--on-stop: expected hold, land or none, got {on_stop!r}")
    opts = FlyOptions(
        takeoff_m=takeoff,
        duration_s=duration,
        wait_for_pilot=wait_for_pilot,
        i_know_real=i_know,
        land=land,
        on_stop=on_stop,  # type: ignore[arg-type]
        baseline=baseline,  # type: ignore[arg-type]
        ulog_path=ulog,
        connect_timeout_s=timeout,
        map_path=map_file,
        serve_url=serve,
    )

    def say(line: str, level: int) -> None:  # syslog levels: 4 and below warn
        typer.echo(f"{'warning' if level <= 4 else 'note'}: {line}", err=True)

    res = run(config, connect, opts, tuple(set_ or ()), on_event=say)
    if json_out:
        typer.echo(json.dumps(fly_json(res), indent=2))
    else:
        for line in fly_text(res):
            typer.echo(line)
    if res.exit_code:
        raise typer.Exit(res.exit_code)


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
    import json
    import signal
    import threading

    from quadtune.commands import sitl as cmd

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
    stop = threading.Event()
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, lambda *_: stop.set())

    def say(msg: str) -> None:
        typer.echo(f"note: sitl: {msg}", err=True)

    try:
        res = cmd.run_sitl(config, tuple(set_ or ()), opts, stop, say)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    from quadtune.render import sitl as render_sitl

    if json_out:
        typer.echo(json.dumps(render_sitl.sitl_json(res), indent=2, allow_nan=False))
    say(render_sitl.summary_line(res))
    if res.diverged:
        typer.echo(f"error: {config}: simulated vehicle diverged {res.diverged}", err=True)
        raise typer.Exit(res.exit_code)
