"""QGroundControl ``.params`` files: export, import, and timestamped backups.

The format is tab-separated, one parameter a line, ``#`` comments::

    # Vehicle-Id Component-Id Name Value Type
    1	1	TRJ_K_F	2.06	9

Type is the MAV_PARAM_TYPE number (9 REAL32, 6 INT32). REAL32 values are written with the
shortest decimal that round-trips through float32, integers as integers. A backup records what
the vehicle holds, so ``nan``/``inf`` are read back as such (only a config's values must be
finite).
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from quadtune.core.errors import ConfigError
from quadtune.fileio import atomic_write_text
from quadtune.mavlink.params import NAME_MAX, REAL32, TYPE_NAMES, Value, float32_repr


@dataclass(frozen=True)
class ParamEntry:
    """One line of a .params file."""

    system: int
    component: int
    name: str
    value: Value
    param_type: int


def format_value(value: Value, param_type: int) -> str:
    """The text QGC would accept for ``value`` of ``param_type``."""
    v = float32_repr(value, param_type)
    if param_type == REAL32:
        return repr(float(v))
    return str(int(v))


def dumps(entries: list[ParamEntry], header: str = "") -> str:
    """The text of a .params file holding ``entries``."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    lines.append("# Vehicle-Id Component-Id Name Value Type")
    for e in entries:
        v = format_value(e.value, e.param_type)
        lines.append(f"{e.system}\t{e.component}\t{e.name}\t{v}\t{e.param_type}")
    return "\n".join(lines) + "\n"


def write(path: Path, entries: list[ParamEntry], header: str = "") -> Path:
    """Write ``entries`` to ``path`` (atomically: a temp file, then rename); return the path."""
    path = Path(path)
    try:
        atomic_write_text(path, dumps(entries, header))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot write the parameter file ({exc.strerror})") from None
    return path


def loads(text: str, where: str = "<params>") -> list[ParamEntry]:
    """Parse .params text; a malformed line raises ConfigError naming ``where:line``."""
    entries: list[ParamEntry] = []
    seen: set[str] = set()
    for lineno, line in enumerate(text.splitlines(), 1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        fields = stripped.split("\t") if "\t" in stripped else stripped.split()
        at = f"{where}:{lineno}"
        if len(fields) != 5:
            raise ConfigError(
                f"{at}: expected 5 fields 'vehicle component name value type', "
                f"found {len(fields)}: {stripped[:60]!r}"
            )
        sys_s, comp_s, name, value_s, type_s = (f.strip() for f in fields)
        try:
            system, component, ptype = int(sys_s), int(comp_s), int(type_s)
        except ValueError:
            raise ConfigError(
                f"{at}: expected integer vehicle id, component id and type, "
                f"found {sys_s!r}, {comp_s!r}, {type_s!r}"
            ) from None
        if ptype not in TYPE_NAMES:
            raise ConfigError(
                f"{at}: expected a MAV_PARAM_TYPE in {sorted(TYPE_NAMES)}, found {ptype}"
            )
        if not name or len(name) > NAME_MAX or not name.isascii():
            raise ConfigError(
                f"{at}: expected an ASCII name of 1..{NAME_MAX} chars, found {name!r}"
            )
        if name in seen:
            raise ConfigError(f"{at}: {name} appears twice")
        seen.add(name)
        value: Value
        try:
            value = float(value_s) if ptype == REAL32 else int(value_s)
        except ValueError:
            kind = "a number" if ptype == REAL32 else "an integer"
            raise ConfigError(f"{at}: {name}: expected {kind}, found {value_s!r}") from None
        entries.append(ParamEntry(system, component, name, value, ptype))
    return entries


def read(path: Path) -> list[ParamEntry]:
    """Read a .params file; raise ConfigError if it is missing, empty or malformed."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such parameter file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read it as a QGC .params text file ({exc})") from None
    entries = loads(text, str(path))
    if not entries:
        raise ConfigError(f"{path}: expected at least one parameter line, found none")
    return entries


def backup_path(next_to: Path, label: str = "backup", now: datetime | None = None) -> Path:
    """``<dir>/<stem>.<label>-YYYYmmddTHHMMSSZ.params`` beside ``next_to``, never overwriting."""
    now = now or datetime.now(UTC)
    next_to = Path(next_to)
    stamp = now.strftime("%Y%m%dT%H%M%SZ")
    base = next_to.with_name(f"{next_to.stem}.{label}-{stamp}")
    path, n = base.with_name(base.name + ".params"), 1
    while path.exists():
        path, n = base.with_name(f"{base.name}-{n}.params"), n + 1
    return path
