"""Atomic file writes: a temp file next to the target, then ``os.replace``.

A crash or an error mid-write leaves the previous file (or none) in place, never half a file.
The new file gets the mode a plain ``open(path, "w")`` would give (0o666 minus the umask), or
the mode asked for (e.g. an existing config's).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO


def default_mode() -> int:
    """0o666 minus the process umask."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


@contextlib.contextmanager
def atomic_open(path: Path | str, mode: int | None = None) -> Iterator[BinaryIO]:
    """A binary file to write; on success it replaces ``path``, on any error it is removed."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        os.chmod(tmp, default_mode() if mode is None else mode)
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: Path | str, data: bytes, mode: int | None = None) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_open(path, mode) as fh:
        fh.write(data)


def atomic_write_text(path: Path | str, text: str, mode: int | None = None) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"), mode)


def _nearest_existing(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_output_file(path: Path | str, option: str) -> Path:
    """Raise ConfigError unless ``path`` can be written as a file (checked before any work)."""
    from quadtune.core.errors import ConfigError

    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"{option} {p}: is a directory; expected a file name")
    base = _nearest_existing(p.parent)
    if not base.is_dir():
        raise ConfigError(f"{option} {p}: {base} is not a directory")
    if not os.access(base, os.W_OK | os.X_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise ConfigError(f"{option} {p}: not writable")
    return p


def check_output_dir(path: Path | str, option: str) -> Path:
    """Raise ConfigError unless ``path`` is, or can be made, a writable directory."""
    from quadtune.core.errors import ConfigError

    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{option} {p}: is an existing file; expected a directory")
    base = _nearest_existing(p)
    if not base.is_dir():
        raise ConfigError(f"{option} {p}: {base} is not a directory")
    if not os.access(base, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {p}: not writable")
    return p
