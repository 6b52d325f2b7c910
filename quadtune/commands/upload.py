"""``quadtune upload``: a config's mapped values, or a ``.params`` backup, onto the vehicle.

The plan comes from a scenario config and the parameter map (:func:`upload_config`) or from a
QGC ``.params`` backup (:func:`restore`); :mod:`quadtune.mavlink.upload` carries it out with the
safety steps (backup, write, verify, roll back). Nothing here prints: progress goes to
``on_event``, the outcome into :class:`~quadtune.mavlink.upload.UploadResult`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path

from quadtune.config import load_config
from quadtune.core.errors import ConfigError
from quadtune.mavlink import paramfile
from quadtune.mavlink.link import Link, parse_url
from quadtune.mavlink.parammap import Planned, check_plan, load_param_map, plan_from_config
from quadtune.mavlink.upload import (
    Confirm,
    OnEvent,
    UploadOptions,
    UploadResult,
    export,
    run_plan,
)

__all__ = [
    "upload_config",
    "restore",
    "upload_or_restore",
    "check_options",
    "UploadOptions",
    "UploadResult",
]

TIMEOUT_MIN_S, TIMEOUT_MAX_S = 0.05, 600.0


def check_options(url: str | None, opts: UploadOptions, link_factory: object = None) -> None:
    """Refuse bad options before any work: the timeout, the URL's form, the output paths."""
    t = opts.timeout_s
    if not (math.isfinite(t) and TIMEOUT_MIN_S <= t <= TIMEOUT_MAX_S):
        raise ConfigError(
            f"--timeout: expected seconds from {TIMEOUT_MIN_S:g} to {TIMEOUT_MAX_S:g}, found {t!r}"
        )
    if url is not None and link_factory is None:
        parse_url(url)
    if opts.export_path is not None and url is not None and not opts.dry_run:
        raise ConfigError(
            f"--export {opts.export_path} writes the planned values to a file, never to the "
            "vehicle: add --dry-run to also compare them with the vehicle, or drop --export "
            "to upload"
        )
    if opts.backup_path is not None:
        _check_output(opts.backup_path, "--backup", keep_existing=not opts.force)
    if opts.export_path is not None:
        _check_output(opts.export_path, "--export", keep_existing=False)


def _check_output(path: Path, option: str, keep_existing: bool) -> None:
    """ConfigError unless ``path`` can be created (or, unless ``keep_existing``, replaced)."""
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise ConfigError(f"{option} {path}: is a directory, expected a file path")
    if not parent.is_dir():
        raise ConfigError(f"{option} {path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {path}: directory {parent} is not writable")
    if keep_existing and (path.exists() or path.is_symlink()):
        raise ConfigError(
            f"{option} {path}: exists; not replaced (pass --force to replace it, "
            "or choose another path)"
        )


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
    from quadtune.resources import scenario_path

    opts = options or UploadOptions()
    config = scenario_path(Path(config))
    if url is None and opts.export_path is None:
        raise ConfigError("upload needs --connect URL (or --export FILE alone, to write offline)")
    check_options(url, opts, link_factory)
    cfg = load_config(config, overrides=tuple(overrides))
    pmap = load_param_map(map_path)
    planned, skipped = plan_from_config(cfg, pmap, where=str(config))
    mode = "upload" if url is not None else "export"
    res = UploadResult(mode=mode, url=url, skipped=skipped, dry_run=opts.dry_run)
    for note in skipped:
        (on_event or (lambda _m: None))(f"skipped {note}")
    if opts.export_path is not None:
        res.export_path = export(planned, opts.export_path, f"quadtune export of {config}\n")
        res.n_exported = len(planned)
    if url is None:
        return res
    return run_plan(url, planned, res, opts, config, confirm, on_event, link_factory, "backup")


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
    if opts.export_path is not None:
        raise ConfigError(f"--export goes with CONFIG, not with --restore {backup}")
    check_options(url, opts, link_factory)
    entries = paramfile.read(backup)
    planned = [Planned(e.name, e.value, e.param_type) for e in entries]
    check_plan(planned, where=str(backup), limits=False)  # values the vehicle held before
    res = UploadResult(mode="restore", url=url, dry_run=opts.dry_run)
    return run_plan(url, planned, res, opts, backup, confirm, on_event, link_factory, "pre-restore")


def upload_or_restore(
    config: Path | str | None,
    url: str | None,
    *,
    restore_path: Path | str | None = None,
    map_path: Path | str | None = None,
    overrides: Sequence[str] = (),
    options: UploadOptions | None = None,
    confirm: Confirm | None = None,
    on_event: OnEvent | None = None,
) -> UploadResult:
    """``upload``: the config's values (:func:`upload_config`), or with ``restore_path`` a
    ``.params`` backup (:func:`restore`); exactly one of them."""
    if restore_path is not None:
        if config is not None:
            raise ConfigError(
                f"give either CONFIG ({config}) or --restore ({restore_path}), not both"
            )
        if url is None:
            raise ConfigError(f"--restore {restore_path} needs --connect URL")
        return restore(restore_path, url, options=options, confirm=confirm, on_event=on_event)
    if config is None:
        raise ConfigError("upload needs CONFIG (a scenario YAML) or --restore BACKUP")
    return upload_config(
        config,
        url,
        map_path=map_path,
        overrides=overrides,
        options=options,
        confirm=confirm,
        on_event=on_event,
    )
