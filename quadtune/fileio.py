"""Atomic file writes: a temp file next to the target, then ``os.replace``.

A crash or an error mid-write leaves the previous file (or none) in place, never half a file.
The new file gets the mode a plain ``open(path, "w")`` would give (0o666 minus the umask), or
the mode asked for (e.g. an existing config's).

This is the home of output-path errors: any OSError making or writing an output (mkdir, the
temp file, a write that hits a full disk, the final replace) becomes one
:class:`~quadtune.core.errors.OutputError` naming the path and the reason.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from quadtune.core.errors import OutputError, QuadtuneError


def default_mode() -> int:
    """0o666 minus the process umask."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def reason(exc: OSError) -> str:
    """The OS's words for ``exc`` (``No space left on device``), never the exception's name."""
    return exc.strerror or os.strerror(exc.errno or 0) or "input/output error"


def output_error(path: Path | str, exc: OSError, what: str = "output") -> OutputError:
    """One line for an OSError on an output: ``PATH: cannot write the WHAT (REASON)``."""
    return OutputError(
        f"{path}: cannot write the {what} ({reason(exc)})", exc.errno, reason(exc), str(path)
    )


def probe_directory(directory: Path) -> str | None:
    """None if a file can be created in ``directory`` now, else why not.

    ``os.access`` says yes to root on a read-only mount's files and on pseudo file systems
    (``/proc``); creating (and at once removing) a temp file there is the only sure test.
    """
    try:
        fd, tmp = tempfile.mkstemp(prefix=".quadtune-probe.", dir=directory)
    except OSError as exc:
        return reason(exc)
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(tmp)
    return None


def make_out_dir(out_dir: Path, option: str, error: type[Exception] = ValueError) -> None:
    """Create the output directory ``out_dir`` (and its parents) before any work, or raise
    ``error`` naming ``option``: an existing non-directory, a failed mkdir, no write access."""
    if out_dir.exists() and not out_dir.is_dir():
        raise error(f"{option} {out_dir}: exists and is not a directory")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise error(f"{option} {out_dir}: cannot create the directory ({exc.strerror})") from None
    if not os.access(out_dir, os.W_OK | os.X_OK):
        raise error(f"{option} {out_dir}: directory is not writable")
    why = probe_directory(out_dir)
    if why is not None:
        raise error(f"{option} {out_dir}: cannot write in the directory ({why})")


@contextlib.contextmanager
def atomic_open(
    path: Path | str, mode: int | None = None, exclusive: bool = False
) -> Iterator[BinaryIO]:
    """A binary file to write; on success it replaces ``path``, on any error it is removed.

    With ``exclusive`` an existing ``path`` is never replaced: FileExistsError instead (the
    complete file is hard-linked into place, which fails if the name is taken).
    """
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    except OSError as exc:
        raise output_error(path, exc) from None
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
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and not isinstance(exc, QuadtuneError | FileExistsError):
            raise output_error(path, exc) from None
        raise


def atomic_write_bytes(path: Path | str, data: bytes, mode: int | None = None) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_open(path, mode) as fh:
        fh.write(data)


def atomic_write_text(path: Path | str, text: str, mode: int | None = None) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"), mode)


def read_regular(
    path: Path | str, what: str, max_bytes: int, error: type[Exception] = ValueError
) -> bytes:
    """The bytes of the regular file at ``path``, at most ``max_bytes``, or ``error``.

    Refuses what is not a regular file (a FIFO or a device would block or never end) before
    opening it, opens without blocking, checks again on the open handle and never reads more
    than ``max_bytes + 1`` bytes. Messages name the file and ``what`` it is.
    """
    import stat

    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise error(f"{path}: {what} not found") from None
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{path}: the {what} is not a regular file ({_kind(st.st_mode)})")
    if st.st_size > max_bytes:
        raise error(f"{path}: the {what} is {st.st_size} bytes; the limit is {max_bytes} bytes")
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} ({exc.strerror})") from None
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):  # replaced since the stat
            raise error(f"{path}: the {what} is not a regular file")
        try:
            data = fh.read(max_bytes + 1)
        except OSError as exc:
            raise error(f"{path}: cannot read the {what} ({exc.strerror})") from None
    if len(data) > max_bytes:
        raise error(f"{path}: the {what} is over the limit of {max_bytes} bytes")
    return data


def _kind(mode: int) -> str:
    import stat

    kinds = (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    )
    return next((name for test, name in kinds if test(mode)), "a regular file")


def check_writable(
    path: Path | str, what: str, error: type[Exception] = ValueError, directory: bool = False
) -> None:
    """Before any work: ``path`` (a file or directory to create or replace) can be written.

    The path itself, if it exists, or else its nearest existing ancestor must be a directory
    that this user may write into (``os.access``: root's override counts, as it will at write
    time). An existing file must be a regular, writable file.
    """
    import stat

    path = Path(path)
    if path.exists():
        st = os.stat(path)
        if directory != stat.S_ISDIR(st.st_mode) or not (
            stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)
        ):
            expected = "a directory" if directory else "a regular file"
            raise error(f"{path}: the {what} is not {expected} ({_kind(st.st_mode)})")
        target = path if stat.S_ISDIR(st.st_mode) else path.parent
    else:
        target = path.parent
        while not target.exists() and target != target.parent:
            target = target.parent
    if not target.is_dir():
        raise error(f"{path}: cannot create the {what}: {target} is not a directory")
    if not os.access(target, os.W_OK | os.X_OK):
        raise error(f"{path}: cannot write the {what} ({target}: permission denied)")
    why = probe_directory(target)
    if why is not None:
        raise error(f"{path}: cannot write the {what} ({target}: {why})")


def read_text_regular(
    path: Path | str, what: str, max_bytes: int, error: type[Exception] = OSError
) -> str:
    """:func:`read_regular`, then UTF-8 (a byte-order mark allowed); a bad byte is named by
    its value, offset and line."""
    data = read_regular(path, what, max_bytes, error)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise error(
            f"{path}: the {what} is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset"
            f" {exc.start}, line {line})"
        ) from None
