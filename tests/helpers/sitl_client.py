"""A running ``quadtune sitl`` subprocess and a plain pymavlink client for it.

:class:`SitlProcess` starts the CLI on free ports (its links send to two ``udpin:`` sockets of
ours, as PX4 SITL sends to 14540/14550), waits for its ``ready`` line, and stops it with SIGINT
as a user would. :class:`Client` is a ground-station-like pymavlink peer on one of those ports:
it keeps the newest message of each type, sends commands and waits for their COMMAND_ACK.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from helpers.timing import scaled_s

ROOT = Path(__file__).resolve().parents[2]


class Client:
    """A pymavlink ``udpin:`` peer; :meth:`pump` reads what has arrived into :attr:`latest`."""

    def __init__(self, port: int = 0) -> None:
        """Listen on ``port``; 0 (the default) binds a port the OS picks, kept from then on."""
        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink import mavutil

        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=255, source_component=190
        )
        self.port: int = self.conn.port.getsockname()[1]
        self.latest: dict[str, Any] = {}
        self.seen: list[tuple[float, Any]] = []  # (wall time, message), when recording
        self.recording: set[str] = set()

    def pump(self, timeout_s: float = 0.0) -> None:
        if timeout_s > 0:
            msg = self.conn.recv_match(blocking=True, timeout=timeout_s)
        else:  # pymavlink returns at once for timeout=0 without reading
            msg = self.conn.recv_match(blocking=False)
        while msg is not None:
            kind = msg.get_type()
            self.latest[kind] = msg
            if kind in self.recording:
                self.seen.append((time.monotonic(), msg))
            msg = self.conn.recv_match(blocking=False)

    def wait(self, pred: Callable[[Client], bool], timeout_s: float, what: str) -> None:
        timeout_s = scaled_s(timeout_s)  # the idle-machine wait, stretched by the load
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.pump(0.02)
            if pred(self):
                return
        raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")

    def command(self, command: int, *params: float, timeout_s: float = 3.0) -> int:
        """COMMAND_LONG to system 1, component 1; the COMMAND_ACK result."""
        p = [*params, *([0.0] * (7 - len(params)))]
        self.pump()  # drain first: a socket buffer left full would drop the ACK
        self.latest.pop("COMMAND_ACK", None)
        self.conn.mav.command_long_send(1, 1, command, 0, *p)
        self.wait(
            lambda c: "COMMAND_ACK" in c.latest and c.latest["COMMAND_ACK"].command == command,
            timeout_s,
            f"COMMAND_ACK for {command}",
        )
        return int(self.latest["COMMAND_ACK"].result)

    def set_mode(self, main: int, sub: int = 0, follow_up_s: float = 0.3) -> int:
        """DO_SET_MODE; the last COMMAND_ACK within ``follow_up_s`` of the first (PX4 ACCEPTs,
        then sends TEMPORARILY_REJECTED when the mode is not available)."""
        result = self.command(176, 1, main, sub)
        first = self.latest["COMMAND_ACK"]
        deadline = time.monotonic() + follow_up_s
        while time.monotonic() < deadline:
            self.pump(0.02)
            ack = self.latest.get("COMMAND_ACK")
            if ack is not None and ack is not first and ack.command == 176:
                return int(ack.result)
        return result

    def mode(self) -> tuple[int, int]:
        cm = self.latest["HEARTBEAT"].custom_mode
        return (cm >> 16) & 0xFF, (cm >> 24) & 0xFF

    def armed(self) -> bool:
        return bool(self.latest["HEARTBEAT"].base_mode & 128)

    def close(self) -> None:
        self.conn.close()


class Streamer:
    """Calls ``send()`` from a thread every ``period_s`` of wall time until stopped."""

    def __init__(self, send: Callable[[], None], period_s: float = 0.01) -> None:
        self._send, self._period = send, period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            self._send()
            self._stop.wait(self._period)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)


def hold_setpoint(client: Client, x: float, y: float, z: float, yaw: float = 0.0) -> None:
    """SET_POSITION_TARGET_LOCAL_NED: position and yaw only (LOCAL_NED)."""
    mask = 8 | 16 | 32 | 64 | 128 | 256 | 2048  # ignore velocity, acceleration, yaw rate
    client.conn.mav.set_position_target_local_ned_send(
        0, 1, 1, 1, mask, x, y, z, 0, 0, 0, 0, 0, 0, yaw, 0
    )


class SitlProcess:
    """``quadtune sitl CONFIG`` in a subprocess, sending to two client ports of ours."""

    def __init__(self, tmp: Path, *args: str, config: str = "sih_circle") -> None:
        # bound at once on ports the OS picks: a port number found free and bound later can be
        # taken in between by another stand-in starting alongside (seen in CI)
        self.offboard, self.gcs = Client(), Client()
        self.offboard_port, self.gcs_port = self.offboard.port, self.gcs.port
        self.err_lines: list[str] = []
        cmd = [
            sys.executable, "-m", "quadtune.cli", "sitl", config, "--out", str(tmp), "--json",
            "--offboard-local", "127.0.0.1:0", "--gcs-local", "127.0.0.1:0",
            "--offboard-remote", f"127.0.0.1:{self.offboard_port}",
            "--gcs-remote", f"127.0.0.1:{self.gcs_port}", *args,
        ]  # fmt: skip
        self.proc = subprocess.Popen(
            cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        self._reader = threading.Thread(target=self._read_err, daemon=True)
        self._reader.start()
        deadline = time.monotonic() + scaled_s(60.0)  # imports, numba's cache load or compile
        while not any("ready:" in line for line in self.err_lines):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.kill()
                raise RuntimeError("sitl did not start:\n" + "\n".join(self.err_lines))
            time.sleep(0.02)

    def _read_err(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.err_lines.append(line.rstrip("\n"))

    def stop(self, sig: int = signal.SIGINT, timeout_s: float = 60.0) -> tuple[int, dict[str, Any]]:
        """Signal it, wait for the end; (exit code, its --json document)."""
        self.proc.send_signal(sig)
        out, _ = self.proc.communicate(timeout=timeout_s)
        self._reader.join(2.0)
        self.close()
        return self.proc.returncode, json.loads(out)

    def wait_exit(self, timeout_s: float) -> tuple[int, dict[str, Any]]:
        out, _ = self.proc.communicate(timeout=timeout_s)
        self._reader.join(2.0)
        self.close()
        return self.proc.returncode, json.loads(out)

    def close(self) -> None:
        self.offboard.close()
        self.gcs.close()

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
            print("\n".join(self.err_lines))  # shown by pytest when the test failed
        self.close()


def sim_time_s(client: Client) -> float:
    """The vehicle's simulated time, from the newest LOCAL_POSITION_NED (ATTITUDE_QUATERNION)."""
    stamps = [client.latest[k].time_boot_ms for k in ("LOCAL_POSITION_NED", "ATTITUDE_QUATERNION")
              if k in client.latest]  # fmt: skip
    return max(stamps) / 1e3 if stamps else 0.0


def wait_sim(client: Client, seconds: float, timeout_s: float = 30.0) -> None:
    """Wait for ``seconds`` of the vehicle's simulated time, however fast it runs."""
    client.pump()
    end = sim_time_s(client) + seconds
    client.wait(lambda c: sim_time_s(c) >= end, timeout_s, f"{seconds:g} s of simulated time")
