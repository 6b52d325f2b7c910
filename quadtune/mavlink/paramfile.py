"""QGroundControl ``.params`` files: export, import, and timestamped backups.

The format is tab-separated, one parameter a line, ``#`` comments::

    # Vehicle-Id Component-Id Name Value Type
    1	1	TRJ_K_F	2.06	9

Type is the MAV_PARAM_TYPE number (9 REAL32, 6 INT32). REAL32 values are written with the
shortest decimal that round-trips through float32, integers as integers. A backup records what
the vehicle holds, so ``nan``/``inf`` are read back as such; a restore refuses them before
writing (:func:`~quadtune.mavlink.parammap.check_plan`). Whatever :func:`dumps` writes,
:func:`loads` reads back to the same entries.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from quadtune.core.errors import ConfigError
from quadtune.fileio import atomic_open, read_text_regular
from quadtune.mavlink.params import REAL32, TYPE_NAMES, Value, float32_repr, name_problem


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
    clean = "".join(c if c.isprintable() or c == "\n" else "?" for c in header)
    lines = [f"# {line[:200]}" if line else "#" for line in clean.splitlines()]
    lines.append("# Vehicle-Id Component-Id Name Value Type")
    for e in entries:
        v = format_value(e.value, e.param_type)
        lines.append(f"{e.system}\t{e.component}\t{e.name}\t{v}\t{e.param_type}")
    return "\n".join(lines) + "\n"


def write(path: Path, entries: list[ParamEntry], header: str = "", overwrite: bool = True) -> Path:
    """Write ``entries`` to ``path`` atomically (a temp file, then rename); return the path.

    With ``overwrite`` False an existing ``path`` is never replaced (ConfigError).
    """
    path = Path(path)
    try:
        with atomic_open(path, exclusive=not overwrite) as fh:
            fh.write(dumps(entries, header).encode("utf-8"))
    except FileExistsError:
        raise ConfigError(f"{path}: exists; not replaced (pass --force to replace it)") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot write the parameter file ({exc.strerror})") from None
    return path


MAX_FILE_BYTES = 1 << 20  # 1 MiB: PX4's ~1,000 parameters take about 40 kB
MAX_LINE_CHARS = 256  # an exported line is under 60 characters; comments may be longer
MAX_ENTRIES = 10_000
_INT_TEXT = re.compile(r"[-+]?\d{1,12}")
_REAL_TEXT = re.compile(r"[-+]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d{1,3})?|nan|inf)")


def _parse_line(stripped: str, at: str) -> ParamEntry:
    """One parameter line (already stripped); ConfigError naming ``at`` when malformed."""
    fields = stripped.split("\t") if "\t" in stripped else stripped.split()
    if len(fields) != 5:
        raise ConfigError(
            f"{at}: expected 5 fields 'vehicle component name value type', "
            f"found {len(fields)}: {stripped[:60]!r}"
        )
    sys_s, comp_s, name, value_s, type_s = (f.strip() for f in fields)
    ids = (sys_s, comp_s, type_s)
    if not all(x.isascii() and x.isdigit() and len(x) <= 3 and int(x) <= 255 for x in ids):
        raise ConfigError(
            f"{at}: expected vehicle id, component id and type as integers 0..255, "
            f"found {sys_s[:12]!r}, {comp_s[:12]!r}, {type_s[:12]!r}"
        )
    system, component, ptype = (int(x) for x in ids)
    if ptype not in TYPE_NAMES:
        raise ConfigError(f"{at}: expected a MAV_PARAM_TYPE in {sorted(TYPE_NAMES)}, found {ptype}")
    problem = name_problem(name)
    if problem is not None:
        raise ConfigError(f"{at}: {problem}")
    pattern, kind = (_REAL_TEXT, "a number") if ptype == REAL32 else (_INT_TEXT, "an integer")
    if not pattern.fullmatch(value_s):
        raise ConfigError(f"{at}: {name}: expected {kind}, found {value_s[:40]!r}")
    value: Value = float(value_s) if ptype == REAL32 else int(value_s)
    return ParamEntry(system, component, name, value, ptype)


def loads(text: str, where: str = "<params>") -> list[ParamEntry]:
    """Parse .params text; a malformed line raises ConfigError naming ``where:line``.

    Accepts what :func:`dumps` writes (and QGC's files): tab- or blank-separated fields, ``#``
    comments, a BOM. Refuses control characters, lines over MAX_LINE_CHARS, more than
    MAX_ENTRIES parameters, and names or numbers that :func:`dumps` could not have written.
    """
    entries: list[ParamEntry] = []
    seen: set[str] = set()
    for lineno, line in enumerate(text.removeprefix("\ufeff").split("\n"), 1):
        at = f"{where}:{lineno}"
        line = line.removesuffix("\r")
        if len(line) > MAX_LINE_CHARS:
            raise ConfigError(
                f"{at}: line of {len(line)} characters, expected at most {MAX_LINE_CHARS}"
            )
        if any(ord(c) < 32 and c != "\t" for c in line):
            raise ConfigError(f"{at}: control character in the line (a NUL or similar)")
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        entry = _parse_line(stripped, at)
        if entry.name in seen:
            raise ConfigError(f"{at}: {entry.name} appears twice")
        seen.add(entry.name)
        entries.append(entry)
        if len(entries) > MAX_ENTRIES:
            raise ConfigError(f"{at}: more than {MAX_ENTRIES} parameters")
    return entries


def read(path: Path) -> list[ParamEntry]:
    """Read a .params file; raise ConfigError if it is missing, empty or malformed.

    Only a regular file of at most MAX_FILE_BYTES is read (a FIFO is refused, not waited on).
    """
    path = Path(path)
    text = read_text_regular(path, "parameter file", MAX_FILE_BYTES, ConfigError)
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
