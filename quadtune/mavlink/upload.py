"""``quadtune upload``: push config values to the vehicle as parameters, or restore a backup.

The procedure (:func:`apply_plan`), for a plan of ``(name, value, type)``:

1. fetch the vehicle's full parameter list;
2. check every name exists with the planned type (all problems listed at once);
3. diff, float32-aware; ``dry_run`` stops here;
4. refuse if the vehicle is armed (HEARTBEAT base_mode), unless ``allow_armed``;
5. ask ``confirm(changes)``;
6. back up the current values of every planned name (QGC .params);
7. write each changed value, confirmed by an echo of the same name and bytes;
8. re-read the whole list and verify every planned value;
9. on a failure in 7 or 8, write the backup values back and verify them, unless ``no_rollback``.

Plans come from a config and a parameter map (:func:`upload_config`) or from a backup file
(:func:`restore`). Nothing here prints: progress goes to ``on_event``, the outcome into
:class:`UploadResult`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadtune.core.errors import ConfigError, LinkError, QuadtuneError, VehicleStateError
from quadtune.mavlink import paramfile
from quadtune.mavlink.link import Link
from quadtune.mavlink.parammap import (  # noqa: F401 - re-exported for callers of upload
    DEFAULT_MAP,
    Change,
    MapEntry,
    Planned,
    check_against_vehicle,
    diff,
    load_param_map,
    plan_from_config,
    resolve_field,
)
from quadtune.mavlink.params import (
    Session,
    connect,
    decode,
    fetch_all,
    float32_repr,
    same_value,
    set_param,
)

HEARTBEAT_WAIT_MIN_S = 1.5  # autopilots send HEARTBEAT at 1 Hz: wait at least 1.5 periods

Confirm = Callable[[list["Change"]], bool]
OnEvent = Callable[[str], None]


# --- the result ----------------------------------------------------------------------------------


@dataclass
class UploadOptions:
    """Switches of ``quadtune upload``; ``timeout_s`` bounds each exchange with the vehicle."""

    dry_run: bool = False
    allow_armed: bool = False
    no_rollback: bool = False
    backup_path: Path | None = None
    export_path: Path | None = None
    timeout_s: float = 5.0
    retry_s: float | None = None  # None: adapt to the measured round trip
    component: int | None = None  # None: the autopilot; 191: a running ``quadtune fly``


@dataclass
class UploadResult:
    """Everything ``--json`` prints; ``error`` is the failure to raise after reporting."""

    mode: str = "upload"
    url: str | None = None
    target: dict[str, int] | None = None
    changes: list[Change] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    backup_path: Path | None = None
    export_path: Path | None = None
    written: list[str] = field(default_factory=list)
    unconfirmed: list[str] = field(default_factory=list)
    verified: bool = False
    rolled_back: bool = False
    dry_run: bool = False
    cancelled: bool = False
    armed: bool | None = None
    errors: list[str] = field(default_factory=list)
    timings_s: dict[str, float] = field(default_factory=dict)
    rtt_s: list[float] = field(default_factory=list)
    per_param_s: dict[str, float] = field(default_factory=dict)  # write time, retries included
    link_stats: dict[str, int] = field(default_factory=dict)
    error: QuadtuneError | None = None

    @property
    def to_write(self) -> list[Change]:
        return [c for c in self.changes if c.changed]

    def to_json(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "url": self.url,
            "target": self.target,
            "dry_run": self.dry_run,
            "armed": self.armed,
            "changes": [c.to_json() for c in self.changes if c.changed],
            "unchanged": [c.name for c in self.changes if not c.changed],
            "skipped": self.skipped,
            "backup_path": str(self.backup_path) if self.backup_path else None,
            "export_path": str(self.export_path) if self.export_path else None,
            "written": self.written,
            "unconfirmed": self.unconfirmed,
            "verified": self.verified,
            "rolled_back": self.rolled_back,
            "cancelled": self.cancelled,
            "errors": self.errors,
            "timings_s": {k: round(v, 4) for k, v in self.timings_s.items()},
            "per_param_s": {k: round(v, 5) for k, v in self.per_param_s.items()},
            "exit_code": self.error.exit_code if self.error else 0,
        }


# --- the procedure -------------------------------------------------------------------------------


def _verify(s: Session, expected: Sequence[Planned]) -> list[str]:
    """Re-read the whole list; the names whose value differs from ``expected``."""
    now = fetch_all(s)
    bad = []
    for p in expected:
        pv = now.get(p.name)
        if pv is None or not same_value(decode(pv.raw, pv.param_type), p.value, p.param_type):
            bad.append(p.name)
    return bad


def _write_all(
    s: Session, items: Sequence[Planned], res: UploadResult | None, say: OnEvent
) -> list[str]:
    """Write ``items`` in order; the names confirmed. Raises LinkError at the first failure."""
    done: list[str] = []
    for p in items:
        if res is not None:
            res.unconfirmed = [p.name]
        t0 = time.monotonic()
        set_param(s, p.name, p.value, p.param_type)
        done.append(p.name)
        if res is not None:
            res.per_param_s[p.name] = time.monotonic() - t0
            res.written.append(p.name)
            res.unconfirmed = []
        say(f"wrote {p.name} = {float32_repr(p.value, p.param_type)}")
    return done


def _drain(s: Session) -> None:
    """Read what is queued so that :attr:`Session.heartbeat` is fresh (bounded)."""
    for _ in range(256):
        if s.recv(0.0) is None:
            return


def apply_plan(
    s: Session,
    planned: Sequence[Planned],
    res: UploadResult,
    opts: UploadOptions,
    backup_next_to: Path,
    confirm: Confirm | None = None,
    on_event: OnEvent | None = None,
    backup_label: str = "backup",
) -> UploadResult:
    """Run steps 1–9 of the module docstring on session ``s``, filling ``res``."""
    say = on_event or (lambda _msg: None)
    t0 = time.monotonic()
    res.target = {"system": s.target.system, "component": s.target.component}
    current = fetch_all(s)
    res.timings_s["fetch"] = time.monotonic() - t0
    check_against_vehicle(planned, current)
    res.changes = diff(planned, current)
    res.armed = s.heartbeat.armed
    if opts.dry_run or not res.to_write:
        res.verified = not res.to_write  # every value already reads back equal
        return res
    if s.heartbeat.armed and not opts.allow_armed:
        raise VehicleStateError(
            f"system {s.target.system} is armed (HEARTBEAT base_mode has SAFETY_ARMED); "
            "disarm it or pass --allow-armed (nothing written)"
        )
    if confirm is not None and not confirm(res.to_write):
        res.cancelled = True
        res.errors.append("cancelled at the confirmation prompt; nothing written")
        return res
    _drain(s)  # time may have passed at the prompt: look at the newest heartbeat again
    if s.heartbeat.armed and not opts.allow_armed:
        raise VehicleStateError(
            f"system {s.target.system} armed while waiting for confirmation (nothing written)"
        )

    # Backup first: the vehicle's values of every planned name, before anything changes.
    sysid, compid = s.target.system, s.target.component
    backup = [
        paramfile.ParamEntry(sysid, compid, p.name, decode(current[p.name].raw, p.param_type),
                             p.param_type)
        for p in planned
    ]  # fmt: skip
    path = opts.backup_path or paramfile.backup_path(backup_next_to, backup_label)
    res.backup_path = paramfile.write(
        path, backup, header=f"quadtune {res.mode} {backup_label}: values before writing\n"
    )
    say(f"backup written to {res.backup_path}")

    new_by_name = {p.name: p for p in planned}
    t1 = time.monotonic()
    try:
        _write_all(s, [new_by_name[c.name] for c in res.to_write], res, say)
        res.timings_s["write"] = time.monotonic() - t1
        t2 = time.monotonic()
        bad = _verify(s, planned)
        res.timings_s["verify"] = time.monotonic() - t2
        if bad:
            raise VehicleStateError(f"read back differs from what was written: {', '.join(bad)}")
        res.verified = True
        return res
    except LinkError as exc:
        res.errors.append(str(exc))
        first_error: QuadtuneError = exc
    except KeyboardInterrupt:  # Ctrl-C mid-write: undo like any other failure (again: give up)
        first_error = LinkError("interrupted while writing")
        res.errors.append(str(first_error))
    touched = res.written + res.unconfirmed
    summary = f"wrote {len(res.written)} of {len(res.to_write)}" + (
        f" ({', '.join(res.written)})" if res.written else ""
    )
    if opts.no_rollback:
        res.error = type(first_error)(
            f"{first_error}; {summary}; not rolled back (--no-rollback): restore with "
            f"'quadtune upload --restore {res.backup_path} --connect URL'"
        )
        return res
    say(f"rolling back {len(touched)} parameter(s) from {res.backup_path}")
    backup_by_name = {b.name: b for b in backup}
    undo = [Planned(n, backup_by_name[n].value, backup_by_name[n].param_type) for n in touched]
    patient = dataclasses.replace(s, timeout_s=3.0 * s.timeout_s)  # a link may be returning
    try:
        _write_all(patient, [u for u in undo if u.name in res.written], None, say)
        for u in undo:  # sent but never confirmed: maybe applied, maybe not; the re-read decides
            if u.name not in res.written:
                with contextlib.suppress(LinkError):
                    _write_all(patient, [u], None, say)
        bad = _verify(patient, [Planned(b.name, b.value, b.param_type) for b in backup])
        if bad:
            raise VehicleStateError(f"after rollback, still differs from backup: {', '.join(bad)}")
        res.rolled_back = True
        res.error = type(first_error)(f"{first_error}; {summary}; rolled back from the backup")
    except LinkError as exc:
        res.errors.append(f"rollback failed: {exc}")
        res.error = type(first_error)(
            f"{first_error}; {summary}; rollback failed ({exc}): restore with "
            f"'quadtune upload --restore {res.backup_path} --connect URL'"
        )
    return res


def _open(url: str, opts: UploadOptions, link_factory: Callable[[str], Link] | None) -> Session:
    from quadtune.mavlink.link import MavutilLink

    link = (link_factory or MavutilLink)(url)
    try:
        s = connect(
            link, max(opts.timeout_s, HEARTBEAT_WAIT_MIN_S), where=url, component=opts.component
        )
        s.timeout_s = opts.timeout_s
    except BaseException:
        link.close()
        raise
    if opts.retry_s is not None:
        s.retry_s, s.retry_fixed = opts.retry_s, True
    return s


def _run(
    url: str,
    planned: Sequence[Planned],
    res: UploadResult,
    opts: UploadOptions,
    backup_next_to: Path,
    confirm: Confirm | None,
    on_event: OnEvent | None,
    link_factory: Callable[[str], Link] | None,
    label: str,
) -> UploadResult:
    t0 = time.monotonic()
    s = _open(url, opts, link_factory)
    res.timings_s["connect"] = time.monotonic() - t0
    try:
        apply_plan(s, planned, res, opts, backup_next_to, confirm, on_event, label)
    finally:
        res.rtt_s = list(s.rtt_s)
        res.link_stats = dict(s.stats)
        s.link.close()
        res.timings_s["total"] = time.monotonic() - t0
    return res


def upload_config(
    config: Path | str,
    url: str | None,
    *,
    map_path: Path | str | None = None,
    overrides: Sequence[str] = (),
    options: UploadOptions | None = None,
    confirm: Confirm | None = None,
    on_event: OnEvent | None = None,
    link_factory: Callable[[str], Link] | None = None,
) -> UploadResult:
    """Upload the mapped values of a scenario config to the vehicle at ``url``.

    With ``url`` None, only ``options.export_path`` is written (an offline export).
    """
    from quadtune.config import load_config

    opts = options or UploadOptions()
    config = Path(config)
    if url is None and opts.export_path is None:
        raise ConfigError("upload needs --connect URL (or --export FILE alone, to write offline)")
    cfg = load_config(config, overrides=tuple(overrides))
    pmap = load_param_map(map_path)
    planned, skipped = plan_from_config(cfg, pmap, where=str(config))
    res = UploadResult(mode="upload", url=url, skipped=skipped, dry_run=opts.dry_run)
    for note in skipped:
        (on_event or (lambda _m: None))(f"skipped {note}")
    if opts.export_path is not None:
        res.export_path = export(planned, opts.export_path, f"quadtune export of {config}\n")
    if url is None:
        return res
    return _run(url, planned, res, opts, config, confirm, on_event, link_factory, "backup")


def export(
    planned: Sequence[Planned], path: Path, header: str = "", system: int = 1, component: int = 1
) -> Path:
    """Write ``planned`` as a QGC .params file."""
    return paramfile.write(
        Path(path),
        [paramfile.ParamEntry(system, component, p.name, p.value, p.param_type) for p in planned],
        header,
    )


def restore(
    backup: Path | str,
    url: str,
    *,
    options: UploadOptions | None = None,
    confirm: Confirm | None = None,
    on_event: OnEvent | None = None,
    link_factory: Callable[[str], Link] | None = None,
) -> UploadResult:
    """Put the values of a QGC .params backup back on the vehicle at ``url`` (same safety)."""
    opts = options or UploadOptions()
    backup = Path(backup)
    entries = paramfile.read(backup)
    planned = [Planned(e.name, e.value, e.param_type, str(backup)) for e in entries]
    res = UploadResult(mode="restore", url=url, dry_run=opts.dry_run)
    return _run(url, planned, res, opts, backup, confirm, on_event, link_factory, "pre-restore")


# --- text for the terminal (returned, never printed) --------------------------------------------


def format_changes(changes: Sequence[Change]) -> list[str]:
    """One line per parameter: ``NAME  old -> new`` or ``NAME  value (unchanged)``."""
    if not changes:
        return ["no parameters to change"]
    width = max(len(c.name) for c in changes)
    out = []
    for c in changes:
        old, new = float32_repr(c.old, c.param_type), float32_repr(c.new, c.param_type)
        if c.changed:
            out.append(f"  {c.name:<{width}}  {old} -> {new}")
        else:
            out.append(f"  {c.name:<{width}}  {new} (unchanged)")
    return out


def format_summary(res: UploadResult) -> list[str]:
    """A few lines saying what happened."""
    t = res.target
    where = f"system {t['system']} component {t['component']}" if t else "no vehicle"
    lines = [f"{res.mode}: {where}"]
    lines += [f"skipped {note}" for note in res.skipped]
    if res.export_path:
        lines.append(f"exported {res.export_path}")
    if res.target is None:
        return lines
    n = len(res.to_write)
    if res.dry_run:
        lines.append(f"dry run: {n} to change, {len(res.changes) - n} unchanged; nothing written")
        return lines
    if res.backup_path:
        lines.append(f"backup {res.backup_path}")
    lines.append(
        f"written {len(res.written)} of {n}; verified: {'yes' if res.verified else 'no'}"
        + ("; rolled back" if res.rolled_back else "")
    )
    return lines
