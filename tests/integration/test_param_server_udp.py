"""The parameter server over real UDP on 127.0.0.1, against the project's own client.

The server runs in a thread behind a pymavlink ``udpin:`` socket on a free port, as PX4 serves
its parameters; the client is :mod:`quadtune.mavlink.params` and ``quadtune upload`` itself.
Time: about 3 s (a 900-parameter list at 1,000/s, and one upload).
"""

from __future__ import annotations

import json
import os
import threading
import time

import pytest
from helpers.peers import free_udp_port
from helpers.timing import scaled_s
from typer.testing import CliRunner

from quadtune.cli import app
from quadtune.mavlink.param_server import MavlinkParamPort, ParamServer, range_validator
from quadtune.mavlink.parammap import load_param_map
from quadtune.mavlink.params import INT32, REAL32, connect, decode, fetch_all, read_param, set_param


class UdpParamServer:
    """``server`` behind ``udpin:127.0.0.1:PORT`` with a 1 Hz autopilot HEARTBEAT."""

    def __init__(self, server: ParamServer) -> None:
        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink import mavutil

        self.port = free_udp_port()
        self.url = f"udpout:127.0.0.1:{self.port}"
        self.conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{self.port}",
            source_system=server.system,
            source_component=server.component,
        )
        self.port_ = MavlinkParamPort(server, self.conn.mav, time.monotonic)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        next_hb = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb and self.conn.clients:  # udpin: answer whoever has spoken
                self.conn.mav.heartbeat_send(2, 12, 81, 0, 3)  # quadrotor, PX4, disarmed
                next_hb = now + 1.0
            msg = self.conn.recv_match(blocking=True, timeout=0.002)
            if msg is not None:
                self.port_.on_message(msg)
            self.port_.pump()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.conn.close()


@pytest.fixture
def udp_server():
    made: list[UdpParamServer] = []

    def start(server: ParamServer) -> UdpParamServer:
        made.append(UdpParamServer(server))
        return made[-1]

    yield start
    for m in made:
        m.close()


def big_table() -> dict[str, tuple[int, float | int]]:
    table: dict[str, tuple[int, float | int]] = {
        f"P_{i:04d}": (REAL32, i * 0.5) for i in range(897)
    }
    table.update({"MC_ROLL_P": (REAL32, 6.5), "SYS_AUTOSTART": (INT32, 10016), "NEG": (INT32, -7)})
    return table


def test_full_list_read_and_set_through_the_client(udp_server):
    from quadtune.mavlink.link import MavutilLink

    srv = ParamServer(big_table(), validate=range_validator({"MC_ROLL_P": (0.0, 12.0)}))
    peer = udp_server(srv)
    link = MavutilLink(peer.url)
    try:
        s = connect(link, scaled_s(3.0))
        assert (s.target.system, s.target.component) == (1, 1)
        t0 = time.monotonic()
        got = fetch_all(s)
        took = time.monotonic() - t0
        assert len(got) == 900 and "_HASH_CHECK" not in got
        assert decode(got["NEG"].raw, INT32) == -7  # INT32 bytewise, a NaN pattern as a float
        assert took > 0.8  # paced at 1,000/s: 901 messages cannot arrive in less than 0.9 s
        set_param(s, "MC_ROLL_P", 4.0, REAL32)
        assert srv.get("MC_ROLL_P") == 4.0
        assert decode(read_param(s, "MC_ROLL_P").raw, REAL32) == 4.0
        s.timeout_s = 0.5  # a refused set echoes the old value: the client must time out
        from quadtune.core.errors import LinkTimeout

        with pytest.raises(LinkTimeout):
            set_param(s, "MC_ROLL_P", 99.0, REAL32)
        assert srv.get("MC_ROLL_P") == 4.0 and srv.refusals
    finally:
        link.close()


def test_quadtune_upload_against_the_server(udp_server, tmp_path):
    entries = [e for e in load_param_map() if e.name != "MPC_THR_HOVER"]
    ranges = {e.name: (e.min, e.max) for e in entries}
    table = {e.name: (e.param_type, 0 if e.param_type == INT32 else 1.0) for e in entries}
    table["MPC_THR_HOVER"] = (REAL32, 0.5)
    changes: list[tuple[str, float]] = []
    srv = ParamServer(
        table,
        component=191,
        validate=range_validator(ranges),
        on_change=lambda n, _o, new: changes.append((n, new)),
    )
    peer = udp_server(srv)
    cfg = tmp_path / "c.yaml"
    cfg.write_text("gains: {k_f: 2.5}\ntrim: {hover_thrust: 0.45}\n")
    r = CliRunner().invoke(
        app, ["upload", str(cfg), "--connect", peer.url, "--yes", "--json", "--timeout", "2"]
    )
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["verified"] and out["target"] == {"system": 1, "component": 191}
    assert abs(srv.get("TRJ_K_F") - 2.5) < 1e-6 and abs(srv.get("MPC_THR_HOVER") - 0.45) < 1e-6
    assert ("TRJ_K_F", pytest.approx(2.5)) in changes
