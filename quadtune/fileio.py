"""Atomic file writes (a temp file next to the target, then ``os.replace``) and bounded reads.

A crash or an error mid-write leaves the previous file (or none) in place, never half a file.
:func:`read_text_bounded` reads only regular files (a FIFO would block), up to a size.
The new file gets the mode a plain ``open(path, "w")`` would give (0o666 minus the umask), or
the mode asked for (e.g. an existing config's).
"""

from __future__ import annotations

import contextlib
import os
import stat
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
def atomic_open(
    path: Path | str, mode: int | None = None, exclusive: bool = False
) -> Iterator[BinaryIO]:
    """A binary file to write; on success it replaces ``path``, on any error it is removed.

    With ``exclusive`` an existing ``path`` is never replaced: FileExistsError instead (the
    complete file is hard-linked into place, which fails if the name is taken).
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        os.chmod(tmp, default_mode() if mode is None else mode)
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        if exclusive:
            os.link(tmp, path)
            Path(tmp).unlink()
        else:
            os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_bytes(
    path: Path | str, data: bytes, mode: int | None = None, exclusive: bool = False
) -> None:
    """Write ``data`` to ``path`` atomically (``exclusive``: never replacing a file)."""
    with atomic_open(path, mode, exclusive) as fh:
        fh.write(data)


def atomic_write_text(
    path: Path | str, text: str, mode: int | None = None, exclusive: bool = False
) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically (``exclusive``: never replacing a file)."""
    atomic_write_bytes(path, text.encode("utf-8"), mode, exclusive)


class FileReadError(ValueError):
    """A file that :func:`read_text_bounded` refuses; the message says why (no path in it)."""


def read_text_bounded(path: Path | str, max_bytes: int) -> str:
    """The UTF-8 text of the regular file ``path`` (a BOM is dropped), at most ``max_bytes``.

    Raises FileNotFoundError, OSError, or FileReadError for a non-regular file (FIFO, device,
    directory), a bigger file, or bytes that are not UTF-8 (the message gives the offset).
    """
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except IsADirectoryError:
        raise FileReadError("is a directory, expected a regular file") from None
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise FileReadError("is not a regular file (a FIFO, device or socket?)")
        data = fh.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise FileReadError(f"is larger than {max_bytes} bytes")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        bad = data[exc.start]
        raise FileReadError(f"is not UTF-8 text (byte {exc.start} is {bad:#04x})") from None
