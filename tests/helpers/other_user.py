"""Run quadtune as the unprivileged user ``nobody`` (65534) via ``setpriv``.

Root overrides file permissions, so the permission tests drop to another user. That user must
be able to read the interpreter, the installed dependencies and the package; a clone inside a
private directory (mode 0700, as ``mktemp -d`` and many home directories are) does not allow
it. :func:`skip_unless_nobody_can_run` then skips with the reason instead of failing for where
the clone lives.
"""

from __future__ import annotations

import functools
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from helpers.timing import scaled_s

NOBODY = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"]


@functools.cache
def why_nobody_cannot_run() -> str | None:
    """None when user 65534 can import quadtune's CLI here, else the reason."""
    if os.geteuid() != 0:
        return "needs root to drop to another user"
    if shutil.which("setpriv") is None:
        return "needs setpriv (util-linux)"
    probe = [*NOBODY, sys.executable, "-c", "import quadtune.cli"]
    try:
        res = subprocess.run(probe, cwd="/", capture_output=True, text=True, timeout=scaled_s(60.0))
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"user nobody cannot start {sys.executable}: {exc}"
    if res.returncode == 0:
        return None
    last = (res.stderr.strip().splitlines() or ["?"])[-1]
    return (
        f"user nobody cannot import quadtune from {Path(sys.prefix)} ({last}); the clone or its"
        " venv is in a directory other users cannot read: clone it somewhere readable to run it"
    )


def skip_unless_nobody_can_run() -> None:
    reason = why_nobody_cannot_run()
    if reason is not None:
        pytest.skip(reason)


def run_as_nobody(argv: list[str], cwd: Path | str, env: dict[str, str] | None = None):
    """``python -m quadtune.cli ARGV`` as user 65534 (after :func:`skip_unless_nobody_can_run`)."""
    cmd = [*NOBODY, sys.executable, "-m", "quadtune.cli", *argv]
    return subprocess.run(
        cmd, cwd=cwd, capture_output=True, text=True, timeout=scaled_s(120.0), env=env
    )
