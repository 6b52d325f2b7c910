"""Upload safety through the real pymavlink link and MAVSDK's ParamServer (tests/helpers).

The same cases run on the fake link in tests/unit/test_mavlink_upload.py; here they go through
sockets, the relay (which can set the armed bit in the peer's heartbeats, pace PARAM_VALUEs, or
arm the vehicle after the n-th PARAM_SET) and, for the prompt, the real CLI in a subprocess.
The peer's ``dump()`` (its own view, not read over MAVLink) is the oracle: after every refused
or failed upload it must hold exactly what it held before.

Timing: the peer sends HEARTBEAT at 1 Hz, so each connection costs up to ~1 s; the tests here
take about 12 s together.
"""

from __future__ import annotations

import os
import select
import struct
import subprocess
import sys
import time

import pytest
from helpers.timing import scaled_s

from quadtune.mavlink import paramfile

pytest.importorskip("mavsdk")

CONFIG = """\
gains: {k_f: 2.5, k_z: 1.3, alpha_roll: 5.5}
trim: {torque_frd_nm: [0.001, -0.002, 0.0005], hover_thrust: 0.42}
movement: {z_ref_m: 0.85, v_ref_m_s: 0.3, direction: ccw}
"""
PARAM_REQUEST_LIST, PARAM_REQUEST_READ = 21, 20


@pytest.fixture
def cfg(tmp_path):
    p = tmp_path / "scenario.yaml"
    p.write_text(CONFIG)
    return p


def read_until(proc: subprocess.Popen, needle: str, timeout_s: float) -> str:
    """Read the child's stderr until ``needle`` shows (a prompt has no newline)."""
    assert proc.stderr is not None
    fd, seen, deadline = proc.stderr.fileno(), b"", time.monotonic() + timeout_s
    while needle.encode() not in seen:
        left = deadline - time.monotonic()
        if left <= 0 or proc.poll() is not None:
            raise AssertionError(f"no {needle!r} within {timeout_s} s; stderr so far: {seen!r}")
        if select.select([fd], [], [], min(left, 0.2))[0]:
            seen += os.read(fd, 4096)
    return seen.decode()


def test_vehicle_armed_while_the_real_prompt_waits_is_refused(param_server, udp_relay, cfg):
    # The bug this guards against: after the prompt, the re-check read only what was queued
    # and pymavlink's recv_match(timeout=0) read nothing, so the pre-prompt heartbeat decided.
    peer = param_server()
    relay = udp_relay(peer.port)
    before = peer.dump()
    cmd = [sys.executable, "-m", "quadtune.cli", "upload", str(cfg), "--connect", relay.url,
           "--timeout", "2"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)  # fmt: skip
    try:
        read_until(proc, "write 18 parameter(s)?", scaled_s(30.0))
        relay.armed = True  # the pilot arms while the prompt waits; then the user says yes
        out, err = proc.communicate(b"y\n", timeout=scaled_s(30.0))
    finally:
        proc.kill()
    err_lines = err.decode().strip().splitlines()
    assert proc.returncode == 11, err
    assert err_lines[-1] == "error: system 1 armed while waiting for confirmation (nothing written)"
    assert b"Traceback" not in err and b"written" not in out
    assert peer.dump() == before and list(cfg.parent.glob("*.params")) == []


def test_vehicle_arming_during_the_write_is_rolled_back(param_server, udp_relay, cfg):
    from helpers.udp_relay import Faults

    from quadtune.commands.upload import upload_config
    from quadtune.core.errors import VehicleStateError
    from quadtune.mavlink.upload import UploadOptions

    peer = param_server()
    # 80 ms each way makes the 18 writes last ~3 s, so heartbeats arrive during them; the
    # relay arms the vehicle once the 2nd PARAM_SET has passed.
    slow = Faults(delay_s=0.04)
    relay = udp_relay(peer.port, up=slow, down=slow, arm_after=2)
    before = peer.dump()
    res = upload_config(cfg, relay.url, options=UploadOptions(timeout_s=scaled_s(2.0)))
    assert isinstance(res.error, VehicleStateError), res.errors
    assert "armed during the write" in str(res.error) and res.rolled_back
    assert 2 <= len(res.written) < 18
    assert peer.dump() == before  # every written value put back (and read back by quadtune)


def test_real_link_recv_timing_matches_the_fake(param_server):
    """recv(0.0) returns what has arrived without waiting; recv(t) waits up to t."""
    from quadtune.mavlink.link import MavutilLink, ParamValue
    from quadtune.mavlink.params import connect

    peer = param_server()
    link = MavutilLink(peer.url)
    try:
        connect(link, scaled_s(3.0))
        link.request_read(1, 1, name="TRJ_K_F")
        got: list[object] = []
        deadline = time.monotonic() + scaled_s(2.0)  # loopback answers in ~1 ms when idle
        while not any(isinstance(m, ParamValue) and m.name == "TRJ_K_F" for m in got):
            assert time.monotonic() < deadline, f"no reply to the read: {got}"
            got.append(link.recv(0.0))  # what has arrived, or None
            time.sleep(0.01)
        # Drained, recv(0.0) says None at once instead of waiting for the next heartbeat (1 Hz);
        # a recv that blocked would return a message every time.
        assert None in [link.recv(0.0) for _ in range(20)]
        t0 = time.monotonic()
        msg = link.recv(0.3)  # only a heartbeat can come: it waits 0.3 s unless one does
        assert msg is not None or time.monotonic() - t0 >= 0.25
    finally:
        link.close()


def test_only_the_planned_names_are_read_and_backup_all_reads_the_list(
    param_server, udp_relay, cfg, tmp_path
):
    from quadtune.commands.upload import upload_config
    from quadtune.mavlink.upload import UploadOptions

    peer = param_server("--extra", "100")
    relay = udp_relay(peer.port)
    res = upload_config(cfg, relay.url, options=UploadOptions(timeout_s=scaled_s(2.0)))
    assert res.verified and res.error is None
    sent = relay.stats.up_msgids
    # 18 reads before writing and 18 to verify (a few more if a loaded machine re-sent one)
    assert PARAM_REQUEST_LIST not in sent and 2 * 18 <= sent.count(PARAM_REQUEST_READ) <= 60
    assert len(paramfile.read(res.backup_path)) == 18
    cfg.write_text(CONFIG.replace("k_f: 2.5", "k_f: 2.75"))
    res = upload_config(
        cfg, relay.url, options=UploadOptions(timeout_s=scaled_s(2.0), backup_all=True)
    )
    assert res.verified and PARAM_REQUEST_LIST in relay.stats.up_msgids
    assert {e.name for e in paramfile.read(res.backup_path)} == set(peer.dump())  # all 121
    from quadtune.commands.upload import restore

    full = res.backup_path  # 121 names: more than are read by name, so by the list
    back = restore(full, relay.url, options=UploadOptions(timeout_s=scaled_s(2.0)))
    assert back.verified and back.error is None
    f32 = {e.name: struct.unpack("<f", struct.pack("<f", e.value))[0] if e.param_type == 9
           else e.value for e in paramfile.read(full)}  # fmt: skip
    assert peer.dump() == f32  # the file holds the shortest decimals of the float32 values


def test_existing_backup_file_is_refused_unless_forced(param_server, cfg, tmp_path):
    from typer.testing import CliRunner

    from quadtune.cli import app

    peer = param_server()
    before = peer.dump()
    mine = tmp_path / "mine.params"
    mine.write_text("# my own notes\n")
    args = ["upload", str(cfg), "--connect", peer.url, "--yes", "--backup", str(mine)]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 2 and r.stderr.strip() == (
        f"error: --backup {mine}: exists; not replaced (pass --force to replace it, "
        "or choose another path)"
    )
    assert mine.read_text() == "# my own notes\n" and peer.dump() == before
    r = CliRunner().invoke(app, [*args, "--force", "--timeout", "2"])
    assert r.exit_code == 0, r.stderr
    assert {e.name: e.value for e in paramfile.read(mine)} == {
        k: v for k, v in before.items() if k.startswith(("TRJ_", "MPC_"))
    }


def test_half_a_restore_is_refused_before_the_first_write(param_server, tmp_path):
    from typer.testing import CliRunner

    from quadtune.cli import app

    peer = param_server()
    before = peer.dump()
    bad = tmp_path / "bad.params"
    bad.write_text("1\t1\tTRJ_K_F\t3.5\t9\n1\t1\tTRJ_DIR\t4294967296\t6\n")  # 2**32: not INT32
    r = CliRunner().invoke(app, ["upload", "--restore", str(bad), "--connect", peer.url, "--yes"])
    assert r.exit_code == 2
    assert r.stderr.strip() == (
        f"error: {bad}: TRJ_DIR: 4294967296 does not fit in INT32 (32 bits) (nothing written)"
    )
    assert peer.dump() == before
    good = tmp_path / "bom.params"  # a BOM, as some editors write it, is fine
    good.write_bytes(b"\xef\xbb\xbf# notes\r\n1\t1\tTRJ_K_F\t3.5\t9\r\n")
    r = CliRunner().invoke(
        app, ["upload", "--restore", str(good), "--connect", peer.url, "--yes", "--timeout", "2"]
    )
    assert r.exit_code == 0, r.stderr
    assert peer.dump() == {**before, "TRJ_K_F": 3.5}
