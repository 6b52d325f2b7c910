"""A child process that runs many ``quadtune`` command lines in process, under resource limits.

One subprocess per case costs about a second of imports; this child imports once and runs each
case with click's CliRunner. It reads one JSON case per line on stdin (``{"argv": [...]}``) and
writes one JSON result per line on stdout: exit code, stdout, stderr, a traceback if one
escaped, and the case's wall time. Limits: ``RLIMIT_AS`` (address space) for the whole child,
and a per-case wall-time alarm; a case that hits either is reported, never hidden.

Run as ``python tests/helpers/cli_child.py MEMORY_BYTES CASE_SECONDS``; :func:`run_cases` does
that from a test.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time
import traceback
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any


class CaseTimeout(BaseException):
    """A case ran past its wall-time limit (BaseException: no handler in the code catches it)."""


def _alarm(signum: int, frame: Any) -> None:
    raise CaseTimeout


def _run_one(runner: Any, app: Any, argv: list[str], case_s: float) -> dict[str, Any]:
    start = time.perf_counter()
    signal.setitimer(signal.ITIMER_REAL, case_s)
    try:
        res = runner.invoke(app, argv, catch_exceptions=True)
        out: dict[str, Any] = {
            "exit_code": res.exit_code,
            "stdout": res.stdout,
            "stderr": res.stderr,
            "traceback": None,
        }
        exc = res.exc_info
        if res.exception is not None and not isinstance(res.exception, SystemExit) and exc:
            out["traceback"] = "".join(traceback.format_exception(*exc))
    except CaseTimeout:
        out = {"exit_code": None, "stdout": "", "stderr": "", "traceback": "timeout"}
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
    out["wall_s"] = time.perf_counter() - start
    return out


def main() -> None:
    """The child: limits, imports, then one result line per case line."""
    memory_bytes, case_s = int(sys.argv[1]), float(sys.argv[2])
    resource.setrlimit(resource.RLIMIT_AS, (memory_bytes, memory_bytes))
    signal.signal(signal.SIGALRM, _alarm)
    from typer.testing import CliRunner

    import quadtune.commands.analyze  # noqa: F401  (imports paid once, not per case)
    import quadtune.commands.trim  # noqa: F401
    from quadtune.cli import app

    runner = CliRunner()
    for line in sys.stdin:
        case = json.loads(line)
        os.chdir(case.get("cwd", "."))
        result = _run_one(runner, app, case["argv"], case_s)
        sys.stdout.write(json.dumps(result) + "\n")
        sys.stdout.flush()


def run_cases(
    cases: Iterable[Sequence[str]],
    cwd: Path,
    memory_bytes: int = 3 << 30,
    case_s: float = 20.0,
    total_s: float = 600.0,
) -> list[dict[str, Any]]:
    """Run each argv in one limited child; returns the results in order.

    ``case_s`` and ``total_s`` are hang limits on an idle machine, scaled with the load.
    """
    from helpers.timing import scaled_s

    case_s, total_s = scaled_s(case_s), scaled_s(total_s)
    lines = "".join(json.dumps({"argv": list(a), "cwd": str(cwd)}) + "\n" for a in cases)
    env = {**os.environ, "COLUMNS": "120", "PYTHONWARNINGS": "default"}
    proc = subprocess.run(
        [sys.executable, __file__, str(memory_bytes), str(case_s)],
        input=lines,
        capture_output=True,
        text=True,
        timeout=total_s,
        env=env,
    )
    results = [json.loads(ln) for ln in proc.stdout.splitlines() if ln.strip()]
    if proc.returncode != 0 or len(results) != lines.count("\n"):
        raise AssertionError(
            f"the child stopped after {len(results)} case(s) (exit {proc.returncode}):"
            f" {proc.stderr[-2000:]}"
        )
    return results


if __name__ == "__main__":
    main()
