"""The test suite on a starved machine: busy-loop hogs and a vehicle on PX4's default ports.

    python benchmarks/suite_under_load.py [--hogs 4] [--beside px4|sitl|none] [--idle-s S]
                                          [-- PYTEST ARGS ...]

Starts ``--hogs`` busy-loop processes (default 4: on 2 cores a load average near 6, the load
that once broke the suite) and, beside them, what a developer's machine often runs:

- ``px4`` (default): a real PX4 SITL on the DEFAULT ports (``run-sih DIR -i 0``: 14540, 14550,
  14580, 18570, ...), from ``QUADTUNE_PX4_SITL`` or ``../shared/px4-sitl``;
- ``sitl``: a ``quadtune sitl`` stand-in on the same default ports;
- ``none``: the hogs only.

Then runs ``python -m pytest`` (default ``-q``; pass a file to try it on part of the suite),
stops everything it started by PID (SIGTERM, then SIGKILL), and prints the wall time, the load
average before and after, and, with ``--idle-s`` (the same pytest command's time on the idle
machine, measured in a run of its own), the ratio against it. The issue's target: the whole
suite passes with a ratio <= 3. Exit status: pytest's.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
HOG = "while True: pass"


def _px4_dir() -> Path | None:
    env = os.environ.get("QUADTUNE_PX4_SITL")
    cand = Path(env) if env else REPO.parent / "shared" / "px4-sitl"
    return cand if (cand / "run-sih").is_file() else None


def _start_beside(kind: str, work: Path) -> subprocess.Popen[bytes] | None:
    """The vehicle on PX4's default ports, or None for ``none``."""
    log = (work / f"{kind}.log").open("wb")
    if kind == "px4":
        px4 = _px4_dir()
        if px4 is None:
            sys.exit("error: no PX4 SITL: set QUADTUNE_PX4_SITL or use --beside sitl")
        cmd = [str(px4 / "run-sih"), str(work / "px4"), "-i", "0"]
    elif kind == "sitl":
        exe = shutil.which("quadtune") or str(Path(sys.executable).with_name("quadtune"))
        cmd = [exe, "sitl", "sih_circle", "--out", str(work / "sitl")]
    else:
        return None
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def _stop(proc: subprocess.Popen[bytes]) -> None:
    """SIGTERM to the PID (and its own process group), SIGKILL if it does not end."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def _load() -> str:
    return "{:.1f}/{:.1f}/{:.1f}".format(*os.getloadavg())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hogs", type=int, default=4, help="busy-loop processes (default 4)")
    ap.add_argument("--beside", choices=("px4", "sitl", "none"), default="px4")
    ap.add_argument("--idle-s", type=float, default=None, help="the idle run's time, s")
    ap.add_argument("--settle-s", type=float, default=20.0, help="wait before pytest, s")
    ap.add_argument("pytest_args", nargs="*", default=["-q"])
    args = ap.parse_args()
    started: list[subprocess.Popen[bytes]] = []
    work = Path(tempfile.mkdtemp(prefix="quadtune-under-load-"))
    try:
        for _ in range(args.hogs):
            started.append(subprocess.Popen([sys.executable, "-c", HOG], start_new_session=True))
        beside = _start_beside(args.beside, work)
        if beside is not None:
            started.append(beside)
        time.sleep(args.settle_s)  # the load average climbs; PX4 boots
        if beside is not None and beside.poll() is not None:
            print(f"error: the {args.beside} beside the suite stopped: see {work}", flush=True)
            return 1
        before = _load()
        print(f"note: {args.hogs} hogs, {args.beside} on the default ports; load {before}")
        t0 = time.monotonic()
        rc = subprocess.call([sys.executable, "-m", "pytest", *args.pytest_args], cwd=REPO)
        wall = time.monotonic() - t0
        after = _load()
    finally:
        for proc in started:
            _stop(proc)
    line = f"suite under load: {wall:.0f} s (exit {rc}), load {before} -> {after}"
    if args.idle_s:
        ratio = wall / args.idle_s
        line += f"; idle {args.idle_s:.0f} s: ratio {ratio:.2f} (target <= 3)"
    print(line)
    shutil.rmtree(work, ignore_errors=True)
    return rc


if __name__ == "__main__":
    sys.exit(main())
