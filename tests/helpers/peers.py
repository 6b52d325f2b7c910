"""MAVLink test peers: a free UDP port and the MAVSDK parameter server as a subprocess."""

from __future__ import annotations

from pathlib import Path

_HERE = Path(__file__).resolve().parent


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ParamServerPeer:
    """A running ``mavsdk_param_server.py`` subprocess; ``url`` is the client's URL."""

    def __init__(self, args: tuple[str, ...], log_path: Path) -> None:
        import subprocess
        import sys

        self.port = free_udp_port()
        self.url = f"udpout:127.0.0.1:{self.port}"
        self._log = open(log_path, "w")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(
            [sys.executable, str(_HERE / "mavsdk_param_server.py"), str(self.port), *args],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._log,
            text=True,
        )
        line = self.proc.stdout.readline() if self.proc.stdout else ""
        if not line.startswith("READY"):
            self.stop()
            raise RuntimeError(f"param server did not start: {line!r}; see {log_path}")

    def dump(self) -> dict[str, float | int]:
        """The server's own view of its parameters (not through MAVLink)."""
        import json

        assert self.proc.stdin and self.proc.stdout
        self.proc.stdin.write("dump\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def stop(self) -> None:
        import subprocess

        if self.proc.poll() is None:
            try:
                if self.proc.stdin:
                    self.proc.stdin.write("quit\n")
                    self.proc.stdin.close()
                self.proc.wait(timeout=3)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()
        self._log.close()
