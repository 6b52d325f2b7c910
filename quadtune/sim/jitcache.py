"""numba's on-disk cache of the compiled loop: where it lives, whether it is warm, warming it.

Importing :mod:`quadtune.sim.compiled_loop` compiles the loop (its kernels have explicit
signatures), or loads it from the cache in under a second. The cache sits beside the package, in
``quadtune/sim/__pycache__`` (``compiled_loop.*.nbi``/``.nbc``, ``plant_kernels.*`` and
``polyline.*``), or under
``NUMBA_CACHE_DIR`` when that is set (or in numba's per-user cache when the package directory
is read-only). Deleting those files clears it. numba keys a cached kernel on its own file
alone, so :func:`drop_stale` drops the cached kernels whenever a compiled-in source changed.
Nothing here prints: the CLI says "compiling" when :func:`is_warm` is false.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1]
#: The directory numba caches the loop in (when the package directory is writable).
CACHE_DIR = PACKAGE / "sim" / "__pycache__"
#: Every source compiled into the loop: a change to any of them invalidates the cache.
SOURCES = tuple(
    f"{m}.py"
    for m in (
        "core/frames",
        "core/lawparams",
        "core/movement",
        "core/limits",
        "core/position",
        "core/attitude",
        "core/mixer",
        "core/refderiv",
        "core/se3",
        "core/trajectory",
        "sim/plant_kernels",
        "sim/compiled_records",
    )
)
#: About how long the first compile takes on a 2-core machine (s), for the note that says so.
COMPILE_S = 25
_STAMP = CACHE_DIR / "compiled_loop.sources.sha256"
_CACHED = ("compiled_loop.*.nb[ic]", "plant_kernels.*.nb[ic]", "polyline.*.nb[ic]")


def cache_location() -> Path:
    """Where numba keeps the loop now: ``NUMBA_CACHE_DIR`` if set, else :data:`CACHE_DIR`."""
    env = os.environ.get("NUMBA_CACHE_DIR")
    return Path(env) if env else CACHE_DIR


def sources_digest() -> str:
    """sha256 of the compiled-in sources, in order."""
    return hashlib.sha256(b"".join((PACKAGE / s).read_bytes() for s in SOURCES)).hexdigest()


def drop_stale() -> None:
    """Drop the cached kernels if a compiled-in source changed since they were compiled."""
    try:
        digest = sources_digest()
        if _STAMP.is_file() and _STAMP.read_text() == digest:
            return
        for pattern in _CACHED:
            for f in CACHE_DIR.glob(pattern):
                f.unlink(missing_ok=True)
        CACHE_DIR.mkdir(exist_ok=True)
        _STAMP.write_text(digest)
    except OSError:  # a read-only install: its sources do not change either
        pass


def _indexes() -> list[Path]:
    """The loop's cache index files where numba looks for them (``NUMBA_CACHE_DIR`` alone
    when it is set)."""
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env:
        return list(Path(env).rglob("compiled_loop.*.nbi")) if Path(env).is_dir() else []
    return list(CACHE_DIR.glob("compiled_loop.*.nbi"))


def is_warm() -> bool:
    """True when importing the loop will load it rather than compile it: an index newer than
    the loop's source and the stamp of the compiled-in sources current. A best guess: a cache
    numba cannot use after all only means a compile without the note."""
    try:
        if not _STAMP.is_file() or _STAMP.read_text() != sources_digest():
            return False
    except OSError:
        pass  # a read-only install: the stamp cannot be checked, the index decides
    loop_mtime = (PACKAGE / "sim" / "compiled_loop.py").stat().st_mtime
    return any(f.stat().st_mtime >= loop_mtime for f in _indexes())
