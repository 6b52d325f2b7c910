"""Shared pytest fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

#: The shared PX4 sample logs, beside the repository (never copied into it).
ULOG_SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "ulog-samples"


@pytest.fixture(scope="session")
def ulog_samples() -> Path:
    """Directory of the shared PX4 sample logs; skips when it is not available."""
    if not ULOG_SAMPLES.is_dir():
        pytest.skip(f"shared ULog samples not found at {ULOG_SAMPLES}")
    return ULOG_SAMPLES


# --- MAVLink parameter-server peers (tests/test_mavlink_*.py) ------------------------------------

_TESTS = Path(__file__).resolve().parent


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ParamServerPeer:
    """A running ``tests/mavsdk_param_server.py`` subprocess; ``url`` is the client's URL."""

    def __init__(self, args: tuple[str, ...], log_path: Path) -> None:
        import subprocess
        import sys

        self.port = free_udp_port()
        self.url = f"udpout:127.0.0.1:{self.port}"
        self._log = open(log_path, "w")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(
            [sys.executable, str(_TESTS / "mavsdk_param_server.py"), str(self.port), *args],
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


@pytest.fixture
def param_server(tmp_path):
    """Factory: ``param_server(*args)`` starts a MAVSDK ParamServer peer, stopped at teardown."""
    peers: list[ParamServerPeer] = []

    def start(*args: str) -> ParamServerPeer:
        peer = ParamServerPeer(args, tmp_path / f"param_server_{len(peers)}.log")
        peers.append(peer)
        return peer

    yield start
    for peer in peers:
        peer.stop()


@pytest.fixture
def udp_relay():
    """Factory: ``udp_relay(server_port, **faults)`` starts a tests/udp_relay.py relay thread."""
    import sys

    sys.path.insert(0, str(_TESTS))
    from udp_relay import UdpRelay

    relays: list[UdpRelay] = []

    def start(server_port: int, **kw) -> UdpRelay:
        relay = UdpRelay(server_port, **kw).start()
        relays.append(relay)
        return relay

    yield start
    for relay in relays:
        relay.close()
    sys.path.remove(str(_TESTS))
