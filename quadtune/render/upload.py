"""``quadtune upload`` as JSON and terminal lines (returned, never printed here)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from quadtune.mavlink.parammap import Change
from quadtune.mavlink.params import float32_repr
from quadtune.mavlink.upload import UploadResult

__all__ = ["upload_json", "format_changes", "format_summary"]


def upload_json(res: UploadResult) -> dict[str, Any]:
    """The ``quadtune upload --json`` document (see docs/commands/upload.md)."""
    return {
        "mode": res.mode,
        "url": res.url,
        "target": res.target,
        "dry_run": res.dry_run,
        "armed": res.armed,
        "changes": [c.to_json() for c in res.changes if c.changed],
        "unchanged": [c.name for c in res.changes if not c.changed],
        "skipped": res.skipped,
        "backup_path": str(res.backup_path) if res.backup_path else None,
        "export_path": str(res.export_path) if res.export_path else None,
        "written": res.written,
        "unconfirmed": res.unconfirmed,
        "verified": res.verified,
        "rolled_back": res.rolled_back,
        "cancelled": res.cancelled,
        "errors": res.errors,
        "timings_s": {k: round(v, 4) for k, v in res.timings_s.items()},
        "per_param_s": {k: round(v, 5) for k, v in res.per_param_s.items()},
        "exit_code": res.error.exit_code if res.error else (1 if res.cancelled else 0),
    }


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
    """A few lines saying what happened (the skipped fields are said once, as notes on stderr)."""
    t = res.target
    lines: list[str] = []
    if res.export_path:
        lines.append(f"exported {res.n_exported} parameter(s) to {res.export_path}")
    if t is None:
        return lines
    lines.insert(0, f"{res.mode}: system {t['system']} component {t['component']}")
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
