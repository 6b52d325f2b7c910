"""Store values (trim, designed gains) in a scenario YAML without disturbing the rest of it.

:func:`write_values` sets dotted keys (:func:`write_trim`: ``trim.torque_frd_nm`` and
``trim.hover_thrust``; ``design --write``: gains and controller options) with a ruamel.yaml
round trip, so comments, key order, quoting and every other value stay as they were. The write
is safe against crashes and bad values:

1. the config as it is must load, and the new text is read back as the config loader reads it
   (a value the loader would reject is never stored);
2. a backup of the previous file is written next to it (``<name>.<UTC time>.bak``), complete,
   with the config's permissions;
3. the new text replaces the config through :func:`quadtune.fileio.atomic_write_bytes` (a temp
   file, fsync, ``os.replace``), so the config is always either the old or the new file, never
   half of one.

A symlinked config is written through: the link's target gets the values (and the backup sits
beside the target), the link stays a link. A key that is a YAML alias of another value
(``*zero``) gets a value of its own; the anchored value is left as it was, and an anchored
section is refused. A read-only config (no write bit for its owner) is refused unless forced;
CRLF line endings are kept. :func:`check_config_writable` runs the file checks alone, before
any work.
"""

from __future__ import annotations

import dataclasses
import io
import stat
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from quadtune.core.errors import ConfigError
from quadtune.fileio import atomic_write_bytes

__all__ = [
    "TrimChange",
    "WriteSummary",
    "write_trim",
    "write_values",
    "backup_path_for",
    "check_config_writable",
]

#: Decimals stored: torques to 1e-6 N*m, hover thrust to 1e-4.
TORQUE_DECIMALS = 6
THRUST_DECIMALS = 4


@dataclass(frozen=True)
class TrimChange:
    """One key of a section (``trim``, ``gains``, ...), before and after."""

    key: str  # within the section: ``torque_frd_nm``, ``k_f``
    old: Any
    new: Any
    section: str = ""

    @property
    def keypath(self) -> str:
        """The dotted key path (``gains.k_f``)."""
        return f"{self.section}.{self.key}" if self.section else self.key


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


def _represent_none(representer: Any, value: None) -> Any:
    """``null`` spelled out (ruamel would leave the value empty, ``key:``)."""
    return representer.represent_scalar("tag:yaml.org,2002:null", "null")


def _yaml() -> Any:
    from ruamel.yaml import YAML
    from ruamel.yaml.representer import RoundTripRepresenter

    class _Representer(RoundTripRepresenter):  # a subclass: ruamel's own class stays untouched
        pass

    _Representer.add_representer(float, _represent_float)
    _Representer.add_representer(type(None), _represent_none)
    y = YAML(typ="rt")
    y.Representer = _Representer
    y.preserve_quotes = True
    y.width = 4096
    return y


def _load(path: Path, text: str, what: str) -> Any:
    from ruamel.yaml.comments import CommentedMap
    from ruamel.yaml.error import YAMLError

    try:
        data = _yaml().load(text)
    except YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise ConfigError(f"{path}: YAML syntax error{where}; the {what} was not written") from None
    if data is None:
        return CommentedMap()
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of sections, got {type(data).__name__}")
    return data


def check_config_writable(path: Path | str, *, force: bool = False) -> Path:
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
    mode = stat.S_IMODE(target.stat().st_mode)
    if not force and not mode & stat.S_IWUSR:
        raise ConfigError(
            f"{path}: the config is read-only (mode {mode:04o}); make it writable or pass --force"
        )
    folder = target.parent
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(
            f"{path}: cannot write in {folder} (no write permission for the new file and its"
            " backup); nothing was changed"
        )
    return target


def write_trim(
    path: Path | str,
    torque_frd_nm: tuple[float | None, float | None, float | None] | None,
    hover_thrust: float | None,
    *,
    backup_path: Path | None = None,
    force: bool = False,
) -> WriteSummary:
    """Set the config's trim section to ``torque_frd_nm`` and ``hover_thrust`` (None: keep).

    An axis given as None keeps the config's value (0 when it has none). Raises
    :class:`ConfigError` (and leaves the file untouched) when the file is not a readable YAML
    mapping, is read-only (unless ``force``), its directory is not writable, or the new values
    would not load.
    """
    values: dict[str, Any] = {}
    kept: tuple[str, ...] = ()
    if torque_frd_nm is not None:
        if len(torque_frd_nm) != 3:
            raise ConfigError(f"trim.torque_frd_nm: expected 3 values, got {len(torque_frd_nm)}")
        new = [None if v is None else round(float(v), TORQUE_DECIMALS) + 0.0 for v in torque_frd_nm]
        values["trim.torque_frd_nm"] = new
        kept = tuple(f"torque_frd_nm[{i}]" for i, v in enumerate(new) if v is None)
    if hover_thrust is not None:
        values["trim.hover_thrust"] = round(float(hover_thrust), THRUST_DECIMALS)
    summary = write_values(path, values, "trim", backup_path=backup_path, force=force)
    return WriteSummary(summary.path, summary.backup_path, summary.changes, summary.target, kept)


def write_values(
    path: Path | str,
    values: Mapping[str, Any],
    what: str,
    *,
    backup_path: Path | None = None,
    force: bool = False,
    comments: Mapping[str, str] | None = None,
) -> WriteSummary:
    """Set dotted keys (``gains.k_f``, ``trim.torque_frd_nm``) in a config, comments kept.

    ``comments`` (key -> text) replaces a written key's end-of-line comment, e.g. where the
    value came from (``identify``).

    Sections are created when missing; a list replaces an existing list of the same length in
    place (its flow style and comments stay). ``what`` names the values in messages ("trim",
    "design"). Raises :class:`ConfigError` (and leaves the file untouched) when the file is not a
    readable YAML mapping, fails :func:`check_config_writable`, or the new values would not load;
    otherwise the backup is written first, then the config. A list value may hold None: that
    element keeps the config's value.
    """
    path = Path(path)
    target = check_config_writable(path, force=force)
    try:
        original = target.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config ({exc.strerror})") from None
    _check_loads(target, what)
    crlf = b"\r\n" in original
    data = _load(path, original.decode("utf-8"), what)
    changes = tuple(_set(data, path, key, value) for key, value in values.items())
    for key, text in (comments or {}).items():
        _comment(data, key, text)
    buf = io.StringIO()
    _yaml().dump(data, buf)
    text = buf.getvalue()
    _validate(text, path, what)
    if crlf:
        text = text.replace("\r\n", "\n").replace("\n", "\r\n")
    mode = stat.S_IMODE(target.stat().st_mode)
    backup = backup_path or backup_path_for(target)
    try:
        atomic_write_bytes(backup, original, mode)  # the backup first, complete
        atomic_write_bytes(target, text.encode("utf-8"), mode)  # then the config: one os.replace
    except OSError as exc:
        raise ConfigError(
            f"{path}: cannot write the config or its backup in {target.parent}"
            f" ({exc.strerror}); the config is unchanged"
        ) from None
    return WriteSummary(path, backup, changes, target if target != path else None)


def _set(data: Any, path: Path, key: str, value: Any) -> TrimChange:
    """Set one dotted key in the round-trip tree; the change, before and after."""
    from ruamel.yaml.comments import CommentedMap, CommentedSeq

    *sections, name = key.split(".")
    node = data
    for depth, part in enumerate(sections):
        child = node.get(part)
        if child is None:
            child = CommentedMap()
            node[part] = child
        elif not isinstance(child, dict):
            where = ".".join(sections[: depth + 1])
            raise ConfigError(f"{path}: {where}: expected a mapping, got {type(child).__name__}")
        elif (anchor := _anchor(child)) is not None:
            where = ".".join(sections[: depth + 1])
            raise ConfigError(
                f"{path}: {where}: is anchored (&{anchor}) and may be shared with other"
                f" sections; write {where} out in full, then --write"
            )
        node = child
    old = node.get(name)
    section, _, rest = key.partition(".")
    change = (
        TrimChange(rest, _plain(old), value, section)
        if sections
        else TrimChange(key, _plain(old), value)
    )
    if isinstance(value, list | tuple):
        value = _merged(old, value)
        change = dataclasses.replace(change, new=value)
        aliased = _anchor(old) is not None
        if isinstance(old, CommentedSeq) and len(old) == len(value) and not aliased:
            for i, v in enumerate(value):  # in place: keeps the sequence's style and comments
                old[i] = v
        else:  # a new sequence; an alias (*zero) no longer shares the anchored value
            if aliased:  # the anchor stays in the file even if nothing refers to it any more
                old.yaml_set_anchor(_anchor(old), always_dump=True)
            seq = CommentedSeq(list(value))
            seq.fa.set_flow_style()
            node[name] = seq
    else:
        node[name] = value
    return change


def _comment(data: Any, key: str, text: str) -> None:
    """Set the end-of-line comment of the (already written) dotted ``key``."""
    *sections, name = key.split(".")
    node = data
    for part in sections:
        node = node[part]
    text = "# " + text.replace("\n", " ")
    old = node.ca.items.get(name)
    token = old[2] if old and len(old) > 2 else None
    if token is not None:  # the old comment goes; the lines after it (blank ones) stay
        _, nl, tail = token.value.partition("\n")
        token.value = text + nl + tail
    else:
        node.yaml_add_eol_comment(text, name)


def _anchor(node: Any) -> str | None:
    """The YAML anchor (``&zero``) of a round-trip node, or None."""
    value = getattr(getattr(node, "anchor", None), "value", None)
    return None if value is None else str(value)


def _merged(old: Any, value: Sequence[Any]) -> list[Any]:
    """``value`` with each None replaced by the old element (0.0 without one)."""
    base = _plain(old) if isinstance(old, list) and len(old) == len(value) else None
    return [(0.0 if base is None else base[i]) if v is None else v for i, v in enumerate(value)]


def _check_loads(path: Path, what: str) -> None:
    """The config as it is must load; otherwise its own error, and nothing is written."""
    from quadtune.config import load_config

    try:
        load_config(path)
    except ConfigError as exc:
        raise ConfigError(f"{exc} (fix the config first; the {what} was not written)") from None


def _validate(text: str, path: Path, what: str) -> None:
    """Read the new text as the config loader would (its YAML reader, then the typed build)."""
    from quadtune.config import build_scenario, parse_yaml

    try:
        raw = parse_yaml(text, str(path))
    except ConfigError as exc:  # pragma: no cover - ruamel wrote it
        raise ConfigError(f"{exc}; {path} left unchanged") from None
    try:
        build_scenario(raw or {}, source=str(path))
    except ConfigError as exc:
        raise ConfigError(f"{exc} (new {what} values rejected; {path} left unchanged)") from None
