"""Store trim values in a scenario YAML without disturbing the rest of it.

:func:`write_trim` sets ``trim.torque_frd_nm`` and ``trim.hover_thrust`` with a ruamel.yaml
round trip, so comments, key order, quoting and every other value stay as they were. The write
is safe against crashes and bad values:

1. the config as it is must load, and the new text is read back as the config loader reads it
   (a value the loader would reject is never stored);
2. a backup of the previous file is written next to it (``<name>.<UTC time>.bak``), complete,
   with the config's permissions;
3. the new text replaces the config through :func:`quadtune.fileio.atomic_write_bytes` (a temp
   file, fsync, ``os.replace``), so the config is always either the old or the new file, never
   half of one.

A symlinked config is written through: the link's target gets the trim (and the backup sits
beside the target), the link stays a link. A key that is a YAML alias of another value (``*zero``)
gets a value of its own; the anchored value is left as it was. A read-only config (no write bit
for its owner) is refused unless forced; CRLF line endings are kept.
"""

from __future__ import annotations

import io
import stat
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from quadtune.core.errors import ConfigError
from quadtune.fileio import atomic_write_bytes

__all__ = ["TrimChange", "WriteSummary", "write_trim", "backup_path_for", "check_writable"]

#: Decimals stored: torques to 1e-6 N*m, hover thrust to 1e-4.
TORQUE_DECIMALS = 6
THRUST_DECIMALS = 4


@dataclass(frozen=True)
class TrimChange:
    """One key of the trim section, before and after."""

    key: str
    old: Any
    new: Any


@dataclass(frozen=True)
class WriteSummary:
    """What :func:`write_trim` did."""

    path: Path
    backup_path: Path
    changes: tuple[TrimChange, ...]
    target: Path | None = None  # the file written when ``path`` is a symlink
    kept: tuple[str, ...] = ()  # keys (``torque_frd_nm[1]``) left as they were on purpose


def backup_path_for(path: Path, now: datetime | None = None) -> Path:
    """A free backup name beside ``path``: ``<name>.<YYYYmmddTHHMMSSZ>.bak`` (``-1``.. if taken)."""
    stamp = (now or datetime.now(UTC)).strftime("%Y%m%dT%H%M%SZ")
    cand = path.with_name(f"{path.name}.{stamp}.bak")
    i = 1
    while cand.exists():
        cand = path.with_name(f"{path.name}.{stamp}-{i}.bak")
        i += 1
    return cand


def _plain(value: Any) -> Any:
    """ruamel's round-trip nodes as plain Python values (for the summary)."""
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, bool) or value is None:
        return value
    if isinstance(value, int | float):
        return float(value) if isinstance(value, float) else int(value)
    return value


def _float_text(value: float) -> str:
    """Fixed-point text with a dot (``0.000001``, not ``1e-06``): every YAML 1.1 and 1.2 reader,
    PyYAML included, reads it as a float. Values are rounded before, so 9 decimals are exact."""
    text = f"{value:.9f}".rstrip("0")
    return text + "0" if text.endswith(".") else text


def _represent_float(representer: Any, value: float) -> Any:
    return representer.represent_scalar("tag:yaml.org,2002:float", _float_text(value))


def _yaml() -> Any:
    from ruamel.yaml import YAML
    from ruamel.yaml.representer import RoundTripRepresenter

    class _Representer(RoundTripRepresenter):  # a subclass: ruamel's own class stays untouched
        pass

    _Representer.add_representer(float, _represent_float)
    y = YAML(typ="rt")
    y.Representer = _Representer
    y.preserve_quotes = True
    y.width = 4096
    return y


def _load(path: Path, text: str) -> Any:
    from ruamel.yaml.error import YAMLError

    try:
        data = _yaml().load(text)
    except YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise ConfigError(f"{path}: YAML syntax error{where}; the trim was not written") from None
    return data


def check_writable(path: Path | str, *, force: bool = False) -> Path:
    """The file ``--write`` will replace (a symlink's target), or a :class:`ConfigError`.

    Checked before any work: the config exists and is a regular file, it is not read-only
    (unless ``force``), and its directory accepts the temp file and the backup.
    """
    import os

    path = Path(path)
    target = path.resolve() if path.is_symlink() else path
    if not target.exists():
        raise ConfigError(f"{path}: config file not found; --write needs an existing config")
    if not target.is_file():
        raise ConfigError(f"{path}: expected a regular file to --write, got a directory or device")
    if not force and not stat.S_IMODE(target.stat().st_mode) & stat.S_IWUSR:
        raise ConfigError(
            f"{path}: the config is read-only (mode {stat.S_IMODE(target.stat().st_mode):04o});"
            " make it writable or pass --force"
        )
    folder = target.parent
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(
            f"{path}: cannot write in {folder} (no write permission for the new file and its"
            " backup); nothing was changed"
        )
    return target


def _set_torque(section: Any, new: list[float | None]) -> tuple[TrimChange, list[str]]:
    """Set ``section.torque_frd_nm`` (None: keep that axis); returns the change and kept keys."""
    from ruamel.yaml.comments import CommentedSeq

    old = section.get("torque_frd_nm")
    old_plain = _plain(old)
    base = old_plain if isinstance(old_plain, list) and len(old_plain) == 3 else [0.0, 0.0, 0.0]
    merged = [
        base[i] if v is None else round(float(v), TORQUE_DECIMALS) + 0.0 for i, v in enumerate(new)
    ]
    kept = [f"torque_frd_nm[{i}]" for i, v in enumerate(new) if v is None]
    aliased = isinstance(old, CommentedSeq) and old.anchor.value is not None
    if isinstance(old, CommentedSeq) and len(old) == 3 and not aliased:
        for i, v in enumerate(merged):  # in place: keeps the sequence's style and comments
            old[i] = v
    else:  # a new sequence; an alias (*zero) no longer shares the anchored value
        if aliased:  # the anchor stays in the file even if nothing refers to it any more
            old.yaml_set_anchor(old.anchor.value, always_dump=True)
        seq = CommentedSeq(merged)
        seq.fa.set_flow_style()
        section["torque_frd_nm"] = seq
    return TrimChange("torque_frd_nm", old_plain, merged), kept


def write_trim(
    path: Path | str,
    torque_frd_nm: tuple[float | None, float | None, float | None] | None,
    hover_thrust: float | None,
    *,
    backup_path: Path | None = None,
    force: bool = False,
) -> WriteSummary:
    """Set the config's trim section to ``torque_frd_nm`` and ``hover_thrust`` (None: keep).

    Raises :class:`ConfigError` (and leaves the file untouched) when the file is not a readable
    YAML mapping, is read-only (unless ``force``), its directory is not writable, or the new
    values would not load.
    """
    from ruamel.yaml.comments import CommentedMap

    path = Path(path)
    target = check_writable(path, force=force)
    try:
        original = target.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config ({exc.strerror})") from None
    _check_loads(target)
    crlf = b"\r\n" in original
    data = _load(path, original.decode("utf-8"))
    if data is None:
        data = CommentedMap()
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of sections, got {type(data).__name__}")
    section = data.get("trim")
    if section is None:
        section = CommentedMap()
        data["trim"] = section
    elif not isinstance(section, dict):
        raise ConfigError(f"{path}: trim: expected a mapping, got {type(section).__name__}")
    elif (anchor := getattr(getattr(section, "anchor", None), "value", None)) is not None:
        raise ConfigError(
            f"{path}: trim: is anchored (&{anchor}) and may be shared with other"
            " sections; write the trim section out in full, then --write"
        )

    changes: list[TrimChange] = []
    kept: list[str] = []
    if torque_frd_nm is not None:
        if len(torque_frd_nm) != 3:
            raise ConfigError(f"trim.torque_frd_nm: expected 3 values, got {len(torque_frd_nm)}")
        change, kept = _set_torque(section, list(torque_frd_nm))
        changes.append(change)
    if hover_thrust is not None:
        new_h = round(float(hover_thrust), THRUST_DECIMALS)
        changes.append(TrimChange("hover_thrust", _plain(section.get("hover_thrust")), new_h))
        section["hover_thrust"] = new_h

    buf = io.StringIO()
    _yaml().dump(data, buf)
    text = buf.getvalue()
    _validate(text, path)
    if crlf:
        text = text.replace("\r\n", "\n").replace("\n", "\r\n")
    mode = stat.S_IMODE(target.stat().st_mode)
    backup = backup_path or backup_path_for(target)
    try:
        atomic_write_bytes(backup, original, mode)  # the backup first, complete
        atomic_write_bytes(target, text.encode("utf-8"), mode)  # then the config, in one os.replace
    except OSError as exc:
        raise ConfigError(
            f"{path}: cannot write the config or its backup in {target.parent}"
            f" ({exc.strerror}); the config is unchanged"
        ) from None
    return WriteSummary(
        path, backup, tuple(changes), target if target != path else None, tuple(kept)
    )


def _check_loads(path: Path) -> None:
    """The config as it is must load; otherwise its own error, and nothing is written."""
    from quadtune.config import load_config

    try:
        load_config(path)
    except ConfigError as exc:
        raise ConfigError(f"{exc} (fix the config first; the trim was not written)") from None


def _validate(text: str, path: Path) -> None:
    """Read the new text as the config loader would (its YAML reader, then the typed build)."""
    from quadtune.config import build_scenario, parse_yaml

    try:
        raw = parse_yaml(text, str(path))
    except ConfigError as exc:  # pragma: no cover - ruamel wrote it
        raise ConfigError(f"{exc}; {path} left unchanged") from None
    try:
        build_scenario(raw or {}, source=str(path))
    except ConfigError as exc:
        raise ConfigError(f"{exc} (new trim values rejected; {path} left unchanged)") from None
