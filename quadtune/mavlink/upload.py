"""Push a plan of parameter values to a vehicle safely: backup, write, verify, roll back.

The procedure (:func:`apply_plan`), for a plan of ``(name, value, type)``:

0. check every value of the plan (:func:`~quadtune.mavlink.parammap.check_plan`);
1. read the planned names (PARAM_REQUEST_READ; the full list for ``backup_all`` or big plans);
2. check every name exists with the planned type (all problems listed at once);
3. diff, float32-aware; ``dry_run`` stops here;
4. refuse if the vehicle is armed (HEARTBEAT base_mode), unless ``allow_armed``;
5. ask ``confirm(changes)``, then decide again on a heartbeat sent after the answer;
6. back up the current values of every planned name (or of all, ``backup_all``) as QGC .params;
7. write each changed value, confirmed by an echo of the same name and bytes; stop if a
   heartbeat says the vehicle armed meanwhile (unless ``allow_armed``);
8. read the planned names again and verify every value (and the armed state once more);
9. on a failure in 7 or 8, write the backup values back and verify them, unless ``no_rollback``.

Plans come from a config and a parameter map or from a backup file
(:mod:`quadtune.commands.upload`). Nothing here prints: progress goes to ``on_event``, the outcome
into :class:`UploadResult`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from quadtune.core.errors import LinkError, LinkTimeout, QuadtuneError, VehicleStateError
from quadtune.mavlink import paramfile
from quadtune.mavlink.link import Link, ParamValue
from quadtune.mavlink.parammap import Change, Planned, check_against_vehicle, check_plan, diff
from quadtune.mavlink.params import (
    Session,
    connect,
    decode,
    fetch_all,
    fetch_named,
    float32_repr,
    fresh_heartbeat,
    same_value,
    set_param,
)

HEARTBEAT_WAIT_MIN_S = 1.5  # autopilots send HEARTBEAT at 1 Hz: wait at least 1.5 periods
NAMED_MAX = 64  # plans up to this size are read by name; bigger ones (a full backup) by list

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
    backup_all: bool = False  # back up every parameter of the vehicle, not only the planned ones
    force: bool = False  # an explicit backup_path may replace an existing file
    export_path: Path | None = None
    timeout_s: float = 5.0
    retry_s: float | None = None  # None: adapt to the measured round trip
    component: int | None = None  # None: the autopilot; 191: a running ``quadtune fly``


@dataclass
class UploadResult:
    """Everything ``--json`` prints; ``error`` is the failure to raise after reporting."""

    mode: str = "upload"  # "upload", "restore", or "export" (offline: no vehicle)
    url: str | None = None
    target: dict[str, int] | None = None
    changes: list[Change] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    backup_path: Path | None = None
    export_path: Path | None = None
    n_exported: int = 0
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


# --- the procedure -------------------------------------------------------------------------------


def _fetch(s: Session, names: Sequence[str], everything: bool = False) -> dict[str, ParamValue]:
    """The vehicle's values of ``names`` (read by name), or its whole list."""
    if everything or len(names) > NAMED_MAX:
        return fetch_all(s)
    return fetch_named(s, names)


def _verify(s: Session, expected: Sequence[Planned]) -> list[str]:
    """Read ``expected``'s names again; the names whose value differs."""
    now = _fetch(s, [p.name for p in expected])
    bad = []
    for p in expected:
        pv = now.get(p.name)
        if pv is None or not same_value(decode(pv.raw, pv.param_type), p.value, p.param_type):
            bad.append(p.name)
    return bad


def _refuse_armed(s: Session, opts: UploadOptions | None, when: str) -> None:
    """Raise VehicleStateError if the newest heartbeat says armed (and that is not allowed)."""
    if opts is not None and s.heartbeat.armed and not opts.allow_armed:
        raise VehicleStateError(f"system {s.target.system} {when}")


def _write_all(
    s: Session,
    items: Sequence[Planned],
    res: UploadResult | None,
    say: OnEvent,
    watch: UploadOptions | None = None,
) -> list[str]:
    """Write ``items`` in order; the names confirmed. Raises LinkError at the first failure,
    and VehicleStateError when ``watch`` is given and a heartbeat says the vehicle armed."""
    done: list[str] = []
    for p in items:
        _refuse_armed(s, watch, f"armed during the write (before {p.name})")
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


def _ready_to_write(
    s: Session,
    planned: Sequence[Planned],
    res: UploadResult,
    opts: UploadOptions,
    confirm: Confirm | None,
) -> dict[str, ParamValue] | None:
    """Steps 1-5: fetch, check, diff, refuse when armed, confirm; the fetched list, or None
    when there is nothing (more) to do."""
    t0 = time.monotonic()
    res.target = {"system": s.target.system, "component": s.target.component}
    current = _fetch(s, [p.name for p in planned], opts.backup_all)
    res.timings_s["fetch"] = time.monotonic() - t0
    check_against_vehicle(planned, current)
    res.changes = diff(planned, current)
    res.armed = s.heartbeat.armed
    if opts.dry_run or not res.to_write:
        res.verified = not res.to_write  # every value already reads back equal
        return None
    _refuse_armed(
        s,
        opts,
        "is armed (HEARTBEAT base_mode has SAFETY_ARMED); disarm it or pass --allow-armed "
        "(nothing written)",
    )
    if confirm is None:
        return current
    if not confirm(res.to_write):
        res.cancelled = True
        res.errors.append("cancelled at the confirmation prompt; nothing written")
        return None
    if not opts.allow_armed:
        _recheck_after_prompt(s, res, opts)
    return current


def _recheck_after_prompt(s: Session, res: UploadResult, opts: UploadOptions) -> None:
    """Decide on a heartbeat sent after the prompt returned: the vehicle may have armed."""
    try:
        hb = fresh_heartbeat(s, max(HEARTBEAT_WAIT_MIN_S, s.timeout_s))
    except LinkTimeout as exc:
        raise LinkTimeout(f"{exc} after the confirmation prompt (nothing written)") from None
    res.armed = hb.armed
    _refuse_armed(s, opts, "armed while waiting for confirmation (nothing written)")


def _write_backup(
    s: Session,
    planned: Sequence[Planned],
    current: dict[str, ParamValue],
    res: UploadResult,
    path: Path,
    label: str,
    opts: UploadOptions,
) -> list[paramfile.ParamEntry]:
    """Step 6: the vehicle's values of every planned name (or of all), before anything changes.

    Never replaces an existing file unless ``opts.force`` (checked again when writing).
    """
    sysid, compid = s.target.system, s.target.component
    names = list(current) if opts.backup_all else [p.name for p in planned]
    backup = [
        paramfile.ParamEntry(sysid, compid, n, decode(current[n].raw, current[n].param_type),
                             current[n].param_type)
        for n in names
    ]  # fmt: skip
    what = "every parameter" if opts.backup_all else "the planned parameters"
    res.backup_path = paramfile.write(
        path,
        backup,
        header=f"quadtune {res.mode} {label}: {what}, values before writing\n",
        overwrite=opts.force,
    )
    return backup


def _write_and_verify(
    s: Session, planned: Sequence[Planned], res: UploadResult, opts: UploadOptions, say: OnEvent
) -> QuadtuneError | None:
    """Steps 7-8; the first failure (not raised), or None when every value verified."""
    new_by_name = {p.name: p for p in planned}
    t1 = time.monotonic()
    try:
        _write_all(s, [new_by_name[c.name] for c in res.to_write], res, say, watch=opts)
        res.timings_s["write"] = time.monotonic() - t1
        t2 = time.monotonic()
        bad = _verify(s, planned)
        res.timings_s["verify"] = time.monotonic() - t2
        if bad:
            raise VehicleStateError(f"read back differs from what was written: {', '.join(bad)}")
        _refuse_armed(s, opts, "armed during the write (seen while verifying)")
        res.verified = True
        return None
    except QuadtuneError as exc:
        res.errors.append(str(exc))
        return exc
    except KeyboardInterrupt:  # Ctrl-C mid-write: undo like any other failure (again: give up)
        error = LinkError("interrupted while writing")
        res.errors.append(str(error))
        return error


def _rollback(
    s: Session,
    backup: Sequence[paramfile.ParamEntry],
    res: UploadResult,
    first_error: QuadtuneError,
    summary: str,
    say: OnEvent,
) -> None:
    """Step 9: write the backup values of every touched name back and verify the backup."""
    touched = res.written + res.unconfirmed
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
        planned_names = {c.name for c in res.changes}
        bad = _verify(
            patient,
            [Planned(b.name, b.value, b.param_type) for b in backup if b.name in planned_names],
        )
        if bad:
            raise VehicleStateError(f"after rollback, still differs from backup: {', '.join(bad)}")
        res.rolled_back = True
        res.error = type(first_error)(f"{first_error}; {summary}; rolled back from the backup")
    except QuadtuneError as exc:
        res.errors.append(f"rollback failed: {exc}")
        res.error = type(first_error)(
            f"{first_error}; {summary}; rollback failed ({exc}): restore with "
            f"'quadtune upload --restore {res.backup_path} --connect URL'"
        )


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
    check_plan(planned, limits=False)  # the map's and PX4's limits: checked when planning
    current = _ready_to_write(s, planned, res, opts, confirm)
    if current is None:
        return res
    path = opts.backup_path or paramfile.backup_path(backup_next_to, backup_label)
    backup = _write_backup(s, planned, current, res, path, backup_label, opts)
    say(f"backup written to {res.backup_path}")
    first_error = _write_and_verify(s, planned, res, opts, say)
    if first_error is None:
        return res
    summary = f"wrote {len(res.written)} of {len(res.to_write)}" + (
        f" ({', '.join(res.written)})" if res.written else ""
    )
    if opts.no_rollback:
        res.error = type(first_error)(
            f"{first_error}; {summary}; not rolled back (--no-rollback): restore with "
            f"'quadtune upload --restore {res.backup_path} --connect URL'"
        )
        return res
    _rollback(s, backup, res, first_error, summary, say)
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


def run_plan(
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
    """Connect to ``url``, :func:`apply_plan` there, and close the link whatever happens."""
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


def export(
    planned: Sequence[Planned], path: Path, header: str = "", system: int = 1, component: int = 1
) -> Path:
    """Write ``planned`` as a QGC .params file."""
    return paramfile.write(
        Path(path),
        [paramfile.ParamEntry(system, component, p.name, p.value, p.param_type) for p in planned],
        header,
    )
