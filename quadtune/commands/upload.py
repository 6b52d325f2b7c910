"""``quadtune upload``: a config's mapped values, or a ``.params`` backup, onto the vehicle.

The plan comes from a scenario config and the parameter map (:func:`upload_config`) or from a
QGC ``.params`` backup (:func:`restore`); :mod:`quadtune.mavlink.upload` carries it out with the
safety steps (backup, write, verify, roll back). Nothing here prints: progress goes to
``on_event``, the outcome into :class:`~quadtune.mavlink.upload.UploadResult`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from quadtune.config import load_config
from quadtune.core.errors import ConfigError
from quadtune.mavlink import paramfile
from quadtune.mavlink.link import Link
from quadtune.mavlink.parammap import Planned, load_param_map, plan_from_config
from quadtune.mavlink.upload import (
    Confirm,
    OnEvent,
    UploadOptions,
    UploadResult,
    export,
    run_plan,
)

__all__ = ["upload_config", "restore", "UploadOptions", "UploadResult"]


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
    entries = paramfile.read(backup)
    planned = [Planned(e.name, e.value, e.param_type, str(backup)) for e in entries]
    res = UploadResult(mode="restore", url=url, dry_run=opts.dry_run)
    return run_plan(url, planned, res, opts, backup, confirm, on_event, link_factory, "pre-restore")
