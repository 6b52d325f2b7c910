"""A real PX4 SITL (SIH quadrotor) for tests: one instance per test, on ports of its own.

PX4 is found through ``QUADTUNE_PX4_SITL`` (a directory holding ``run-sih`` and the
``px4-sitl-sih.tar.xz`` build) or ``../shared/px4-sitl`` beside the repository. Without it the
tests that need PX4 skip with one line saying how to get it (and fail under
``QUADTUNE_REQUIRE_SHARED=1``, as CI sets).

Ports: PX4's own instance ports (14580+i, 18570+i, 14280+i, 13030+i, 19450+i) are checked
free, and an instance number is held with a lock file so that two test processes never pick the
same one. The off-board and ground-station links are sent to ports the OS picked, never to
PX4's defaults 14540/14550, so a PX4 or a ``quadtune sitl`` on the default ports may run beside
the suite. PX4 is stopped by its own PID (SIGINT, then SIGKILL).
"""

from __future__ import annotations

import fcntl
import os
import signal
import socket
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from helpers.timing import scaled_s

ROOT = Path(__file__).resolve().parents[2]
NEEDS_PX4 = "needs PX4 SITL"
HOW_TO_GET = (
    "set QUADTUNE_PX4_SITL to a directory with run-sih and px4-sitl-sih.tar.xz "
    "(or place it at ../shared/px4-sitl); build it with `make px4_sitl sihsim_quadx` in a "
    "PX4-Autopilot checkout"
)
#: Instance numbers tried (0..19 are left to people and the defaults; 40+ overlap 14580+i).
INSTANCES = range(20, 40)
#: Every port PX4 binds itself, by instance.
OWN_PORT_BASES = (14580, 18570, 14280, 13030, 19450)
#: Where SIH sends its ground truth (HIL_STATE_QUATERNION), by instance.
TRUTH_PORT_BASE = 19410
BOOT_TIMEOUT_S = 60.0  # 8-12 s idle; scaled with the load (helpers/timing.py)


def px4_dir() -> Path | None:
    """The PX4 SITL directory, or None when there is none."""
    env = os.environ.get("QUADTUNE_PX4_SITL")
    cand = Path(env) if env else ROOT.parent / "shared" / "px4-sitl"
    if (cand / "run-sih").is_file() and (cand / "px4-sitl-sih.tar.xz").is_file():
        return cand
    return None


def _udp_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _os_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _claim_instance() -> tuple[int, IO[str]]:
    """An instance whose PX4 ports are free, held by an exclusive lock file."""
    lock_dir = Path(os.environ.get("TMPDIR", "/tmp"))
    for i in INSTANCES:
        f = open(lock_dir / f"quadtune-px4-instance-{i}.lock", "w")  # noqa: SIM115
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        if all(_udp_free(b + i) for b in (*OWN_PORT_BASES, TRUTH_PORT_BASE)):
            return i, f
        f.close()
    raise RuntimeError(f"no free PX4 instance in {INSTANCES.start}..{INSTANCES.stop - 1}")


@dataclass
class Px4Sitl:
    """One running PX4 SITL; ``offboard_url`` and ``gcs_url`` are the clients' URLs."""

    workdir: Path
    instance: int
    offboard_port: int
    gcs_port: int
    proc: subprocess.Popen[bytes]
    _lock: IO[str]
    _out: IO[bytes]
    started_unix_s: float = field(default_factory=time.time)

    @property
    def offboard_url(self) -> str:
        return f"udpin:127.0.0.1:{self.offboard_port}"

    @property
    def gcs_url(self) -> str:
        return f"udpin:127.0.0.1:{self.gcs_port}"

    @property
    def truth_port(self) -> int:
        return TRUTH_PORT_BASE + self.instance

    @property
    def system_id(self) -> int:
        return self.instance + 1

    @property
    def console(self) -> Path:
        return self.workdir / "px4-console.txt"

    def console_text(self) -> str:
        self._out.flush()
        return self.console.read_text(errors="replace")

    def logs(self) -> list[Path]:
        """PX4's own ULogs of this run, oldest first."""
        return sorted((self.workdir / "rootfs" / "log").glob("*/*.ulg"))

    def flight_logs(self) -> list[Path]:
        """The ULogs PX4 closed at disarm (every one but the open boot log, if any)."""
        return [p for p in self.logs() if p.stat().st_size > 0]

    def stop(self) -> None:
        """SIGINT to PX4's own PID (it closes its log), SIGKILL if it does not exit."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._out.close()
        self._lock.close()


def start_px4(workdir: Path, *extra: str, stock: bool = False) -> Px4Sitl:
    """Start ``run-sih`` in ``workdir`` and wait until PX4's startup script has finished."""
    home = px4_dir()
    if home is None:
        raise RuntimeError(f"{NEEDS_PX4}: {HOW_TO_GET}")
    workdir.mkdir(parents=True, exist_ok=True)
    instance, lock = _claim_instance()
    off, gcs = _os_port(), _os_port()
    while gcs == off:
        gcs = _os_port()
    args = [str(home / "run-sih"), str(workdir), "-i", str(instance)]
    args += ["--offboard-port", str(off), "--gcs-port", str(gcs)]
    if stock:
        args.append("--stock")
    out = open(workdir / "px4-console.txt", "wb")  # noqa: SIM115 - closed in stop()
    proc = subprocess.Popen(
        [*args, *extra], stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT
    )
    px4 = Px4Sitl(workdir, instance, off, gcs, proc, lock, out)
    deadline = time.monotonic() + scaled_s(BOOT_TIMEOUT_S)
    while "Startup script returned successfully" not in px4.console_text():
        if proc.poll() is not None or time.monotonic() > deadline:
            text = px4.console_text()[-3000:]
            px4.stop()
            raise RuntimeError(f"PX4 SITL did not start (instance {instance}):\n{text}")
        time.sleep(0.2)
    return px4
