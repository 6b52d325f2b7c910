"""``quadtune upload``: gains and trims onto the vehicle as MAVLink parameters."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from quadtune.cli.options import SetOpt
from quadtune.commands.upload import UploadOptions, upload_or_restore
from quadtune.core.errors import Declined
from quadtune.mavlink.parammap import Change
from quadtune.render import upload as render_up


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

    def say(msg: str) -> None:
        typer.echo(f"note: {msg}", err=True)

    def show_changes(changes: list[Change]) -> None:
        for line in render_up.format_changes(changes):
            typer.echo(line if not json_out else f"note: {line.strip()}", err=json_out)

    def ask(changes: list[Change]) -> bool:
        if not json_out:
            show_changes(changes)
        return ask_yes_no(f"write {len(changes)} parameter(s)?")

    opts = UploadOptions(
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
    res = upload_or_restore(
        config,
        connect,
        restore_path=restore,
        map_path=map_file,
        overrides=tuple(set_ or ()),
        options=opts,
        confirm=None if yes else ask,  # no prompt: no wait for a heartbeat after it either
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
        raise Declined("cancelled at the prompt: nothing written")


def ask_yes_no(question: str) -> bool:
    """``QUESTION [y/N]: `` on stderr and one line read from stdin; the prompt's line always ends.

    Unlike click's confirm nothing goes to stdout (``--json`` output stays JSON or nothing), and
    when the answer is not echoed (piped input, end of input) a newline ends the prompt's line
    before anything else is printed, an error line included.
    """
    sys.stderr.write(f"{question} [y/N]: ")
    sys.stderr.flush()
    answer = sys.stdin.readline()
    if not answer.endswith("\n") or not sys.stdin.isatty():
        sys.stderr.write("\n")
        sys.stderr.flush()
    return answer.strip().lower() in ("y", "yes")
