"""``quadtune upload`` end to end against a real MAVLink peer: MAVSDK's ParamServer.

Each test starts its own peer subprocess (tests/helpers/mavsdk_param_server.py) on a free UDP
port, and some put tests/helpers/udp_relay.py between client and peer. The peer's ``dump()`` is
the oracle: its own view of the parameters, read without MAVLink.

Timing: the peer sends HEARTBEAT at 1 Hz, so each command spends up to ~1 s connecting; the
timeouts below are chosen around that and say why.
"""

from __future__ import annotations

import json
import math
import struct
import subprocess
import sys

import pytest
from helpers.timing import scaled_s
from typer.testing import CliRunner

from quadtune.cli import app
from quadtune.mavlink import paramfile
from quadtune.mavlink.params import REAL32

pytest.importorskip("mavsdk")

CONFIG = """\
gains: {k_f: 2.5, k_z: 1.3, alpha_roll: 5.5}
trim: {torque_frd_nm: [0.001, -0.002, 0.0005], hover_thrust: 0.42}
movement: {z_ref_m: 0.85, v_ref_m_s: 0.3, direction: ccw}
"""
PARAM_SET = 23
WRITE_ORDER = ["TRJ_K_F", "TRJ_K_Z", "TRJ_A_F", "TRJ_A_Z", "TRJ_A_V", "TRJ_K_ROLL"]  # map order
TIMEOUT = "2"  # s per answer; loopback answers in ~1 ms, so this only bounds a failure


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def expected_after_upload() -> dict[str, float | int]:
    return {
        "TRJ_K_F": f32(2.5), "TRJ_K_Z": f32(1.3), "TRJ_A_F": f32(2.07), "TRJ_A_Z": f32(1.31),
        "TRJ_A_V": 3.0, "TRJ_K_ROLL": 5.0, "TRJ_K_PITCH": 5.0, "TRJ_K_YAW": 5.0,
        "TRJ_A_ROLL": 5.5, "TRJ_A_PITCH": f32(5.1), "TRJ_A_YAW": f32(5.1),
        "TRJ_TRIM_X": f32(0.001), "TRJ_TRIM_Y": f32(-0.002), "TRJ_TRIM_Z": f32(0.0005),
        "TRJ_Z_REF": f32(0.85), "TRJ_V_REF": f32(0.3), "MPC_THR_HOVER": f32(0.42), "TRJ_DIR": 1,
        "SYS_AUTOSTART": 4001, "MC_ROLL_P": 6.5, "COM_ARM_WO_GPS": 1,
    }  # fmt: skip


@pytest.fixture
def cfg(tmp_path):
    p = tmp_path / "scenario.yaml"
    p.write_text(CONFIG)
    return p


def invoke(*args: str, input: str | None = None):
    """Run the CLI in-process: (exit code, stdout, stderr, the ``error:`` line's message)."""
    r = CliRunner().invoke(app, list(args), input=input)
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise r.exception  # a traceback would reach the user: never acceptable
    errors = [line[7:] for line in r.stderr.splitlines() if line.startswith("error: ")]
    assert len(errors) <= 1 and "Traceback" not in r.stderr
    return r.exit_code, r.stdout, r.stderr, errors[0] if errors else ""


def upload_json(*args: str):
    code, out, err, msg = invoke("upload", *args, "--json", "--yes", "--timeout", TIMEOUT)
    return code, json.loads(out), msg


def backups(d):
    return sorted(d.glob("*.backup-*.params"))


def test_happy_path_writes_verifies_and_backs_up(param_server, cfg):
    peer = param_server()
    before = peer.dump()
    code, res, msg = upload_json(str(cfg), "--connect", peer.url)
    assert code == 0, msg
    assert res["target"] == {"system": 1, "component": 1}
    assert res["verified"] is True and res["rolled_back"] is False and res["errors"] == []
    assert peer.dump() == expected_after_upload()  # every value, unrelated ones untouched
    assert sorted(res["written"]) == sorted(c["name"] for c in res["changes"])
    assert len(res["written"]) == 18  # the peer starts away from every mapped value
    dir_change = next(c for c in res["changes"] if c["name"] == "TRJ_DIR")
    assert dir_change == {"name": "TRJ_DIR", "old": -1, "new": 1, "type": "INT32", "changed": True}
    (b,) = backups(cfg.parent)
    assert res["backup_path"] == str(b)
    assert {e.name: e.value for e in paramfile.read(b)} == {
        k: v for k, v in before.items() if k in res["written"]
    }


def test_second_upload_is_all_unchanged_float32_aware(param_server, cfg, tmp_path):
    # The peer stores float32; the config holds float64 values that differ from what comes back
    # (2.06 != f32(2.06)) yet round to it: those must show as unchanged and not be written.
    peer = param_server("--value", "TRJ_K_F=2.06")
    assert peer.dump()["TRJ_K_F"] != 2.06 and peer.dump()["TRJ_K_F"] == f32(2.06)
    cfg.write_text(CONFIG.replace("k_f: 2.5", "k_f: 2.0600000001"))
    code, res, _ = upload_json(str(cfg), "--connect", peer.url, "--dry-run")
    assert code == 0 and "TRJ_K_F" in res["unchanged"]
    assert "TRJ_K_F" not in [c["name"] for c in res["changes"]]
    code, res, _ = upload_json(str(cfg), "--connect", peer.url)
    assert code == 0 and res["verified"]
    code, res, _ = upload_json(str(cfg), "--connect", peer.url)
    assert code == 0 and res["changes"] == [] and res["written"] == [] and res["verified"]
    assert len(res["unchanged"]) == 18 and res["backup_path"] is None


def test_dry_run_changes_nothing_and_shows_the_diff(param_server, cfg):
    peer = param_server()
    before = peer.dump()
    code, out, _err, _ = invoke("upload", str(cfg), "--connect", peer.url, "--dry-run",
                                "--timeout", TIMEOUT)  # fmt: skip
    assert code == 0
    assert "TRJ_K_F        1.0 -> 2.5" in out and "TRJ_DIR        -1 -> 1" in out
    assert "dry run: 18 to change, 0 unchanged; nothing written" in out
    assert peer.dump() == before and backups(cfg.parent) == []


def test_confirmation_prompt(param_server, cfg):
    peer = param_server()
    before = peer.dump()
    code, _out, err, _ = invoke("upload", str(cfg), "--connect", peer.url, "--timeout", TIMEOUT,
                                input="n\n")  # fmt: skip
    assert code != 0 and "write 18 parameter(s)?" in err
    assert peer.dump() == before and backups(cfg.parent) == []
    code, out, _err, msg = invoke("upload", str(cfg), "--connect", peer.url, "--timeout",
                                  TIMEOUT, input="y\n")  # fmt: skip
    assert code == 0, msg
    assert "written 18 of 18; verified: yes" in out and peer.dump() == expected_after_upload()


def test_unreachable_url_is_a_one_line_timeout(tmp_path, cfg):
    from helpers.peers import free_udp_port

    url = f"udpout:127.0.0.1:{free_udp_port()}"  # nobody listens there
    p = subprocess.run(
        [sys.executable, "-m", "quadtune.cli", "upload", str(cfg), "--connect", url, "--yes",
         "--timeout", "0.2"],  # the heartbeat wait is still 1.5 s (HEARTBEAT_WAIT_MIN_S)
        capture_output=True, text=True, timeout=scaled_s(30.0),
    )  # fmt: skip
    assert p.returncode == 10, p.stderr
    assert p.stderr.strip() == f"error: {url}: no vehicle HEARTBEAT within 1.5 s"
    assert "Traceback" not in p.stderr and backups(cfg.parent) == []


def test_missing_names_are_all_listed_before_writing(param_server, cfg):
    peer = param_server("--omit", "TRJ_K_Z", "--omit", "TRJ_A_YAW", "--omit", "MPC_THR_HOVER")
    before = peer.dump()
    code, _out, _err, msg = invoke("upload", str(cfg), "--connect", peer.url, "--yes",
                                   "--timeout", TIMEOUT)  # fmt: skip
    assert code == 11
    assert msg == (
        "3 parameter(s) missing on the vehicle: TRJ_K_Z, TRJ_A_YAW, MPC_THR_HOVER (nothing written)"
    )
    assert peer.dump() == before and backups(cfg.parent) == []


def test_type_mismatch(param_server, cfg):
    peer = param_server("--as-int", "TRJ_V_REF")
    before = peer.dump()
    code, _o, _e, msg = invoke("upload", str(cfg), "--connect", peer.url, "--yes", "--timeout",
                               TIMEOUT)  # fmt: skip
    assert code == 11
    assert "TRJ_V_REF is INT32 on the vehicle, the map says REAL32" in msg and "\n" not in msg
    assert peer.dump() == before


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ("gains.k_f=80", "gains.k_f (TRJ_K_F) = 80.0: out of range, expected 0.01..50"),
        ("trim.torque_frd_nm=[0.9,0,0]", "TRJ_TRIM_X) = 0.9: out of range"),
        ("gains.k_f=.nan", "k_f"),  # rejected by the config loader or by the map check
        ("gains.k_z=.inf", "k_z"),
    ],
)
def test_bad_values_are_refused_before_contacting_the_vehicle(cfg, override, match):
    # No peer at all: the values are checked before connecting, so nothing can be written.
    code, _o, _e, msg = invoke("upload", str(cfg), "--connect", "udpout:127.0.0.1:9", "--yes",
                               "--set", override)  # fmt: skip
    assert code == 2 and match in msg and "\n" not in msg


def test_armed_vehicle_is_refused(param_server, udp_relay, cfg):
    peer = param_server()
    relay = udp_relay(peer.port, armed=True)  # MAVSDK's server cannot be armed: rewrite HEARTBEAT
    before = peer.dump()
    code, _o, _e, msg = invoke("upload", str(cfg), "--connect", relay.url, "--yes", "--timeout",
                               TIMEOUT)  # fmt: skip
    assert code == 11 and "armed" in msg and "--allow-armed" in msg
    assert peer.dump() == before and backups(cfg.parent) == []
    code, res, msg = upload_json(str(cfg), "--connect", relay.url, "--allow-armed")
    assert code == 0 and res["armed"] is True and res["verified"], msg


def test_restore_round_trip_and_malformed_backup(param_server, cfg, tmp_path):
    peer = param_server()
    before = peer.dump()
    code, res, _ = upload_json(str(cfg), "--connect", peer.url)
    assert code == 0 and peer.dump() == expected_after_upload()
    code, back, msg = upload_json("--restore", res["backup_path"], "--connect", peer.url)
    assert code == 0 and back["verified"] and back["mode"] == "restore", msg
    assert peer.dump() == before
    assert "pre-restore" in back["backup_path"]  # the restore itself was backed up first

    bad = tmp_path / "broken.params"
    bad.write_text("# QGC\n1\t1\tTRJ_K_F\t2.5\t9\n1\t1\tTRJ_K_Z\n")
    code, _o, _e, msg = invoke("upload", "--restore", str(bad), "--connect", peer.url)
    assert code == 2 and msg.startswith(f"{bad}:3: expected 5 fields")
    code, _o, _e, msg = invoke("upload", "--connect", peer.url)
    assert code == 2 and "upload needs CONFIG" in msg


def test_export_offline_and_with_a_vehicle(param_server, cfg, tmp_path):
    out = tmp_path / "planned.params"
    code, _o, _e, msg = invoke("upload", str(cfg), "--export", str(out))
    assert code == 0, msg
    got = {e.name: e for e in paramfile.read(out)}
    want = expected_after_upload()
    assert set(got) == {k for k in want if k.startswith(("TRJ_", "MPC_"))}
    for name, e in got.items():
        assert (f32(e.value) if e.param_type == REAL32 else e.value) == want[name]
    peer = param_server()
    before = peer.dump()
    out2 = tmp_path / "planned2.params"
    code, res, _ = upload_json(str(cfg), "--connect", peer.url, "--dry-run", "--export", str(out2))
    assert code == 0 and res["export_path"] == str(out2) and out2.read_text() == out.read_text()
    assert peer.dump() == before


def test_hover_thrust_null_is_skipped_and_said(param_server, cfg):
    cfg.write_text(CONFIG.replace("hover_thrust: 0.42", "hover_thrust: null"))
    peer = param_server()
    code, res, _ = upload_json(str(cfg), "--connect", peer.url)
    assert code == 0 and res["skipped"] == ["MPC_THR_HOVER: trim.hover_thrust is not set"]
    assert peer.dump()["MPC_THR_HOVER"] == 0.5 and "MPC_THR_HOVER" not in res["written"]


# --- through the fault-injecting relay -----------------------------------------------------------


def test_retries_through_loss_duplicates_and_reordering(param_server, udp_relay, cfg):
    from helpers.udp_relay import Faults

    peer = param_server()
    bad = Faults(drop=0.2, duplicate=0.2, reorder=0.2, reorder_s=0.01)
    slow = Faults(**{**vars(bad), "delay_s": 0.005})  # 5 ms latency: retries adapt to it
    relay = udp_relay(peer.port, up=bad, down=slow, seed=11)
    code, res, msg = upload_json(str(cfg), "--connect", relay.url)
    assert code == 0, msg
    assert res["verified"] and peer.dump() == expected_after_upload()
    s = relay.stats
    assert min(s.dropped.values()) > 0 and min(s.duplicated.values()) > 0
    assert min(s.reordered.values()) > 0  # every fault actually happened


def test_link_cut_mid_write_rolls_back_and_loses_nothing(param_server, udp_relay, cfg):
    peer = param_server()
    before = peer.dump()
    # The 6th PARAM_SET reaches the peer, then the link is dead both ways for 2 s: longer than
    # one write's timeout (1 s, so the write fails) and shorter than the rollback's patience
    # (3 x 1 s, so the rollback gets through once the link is back).
    relay = udp_relay(peer.port, cut_at=6, cut_msgid=PARAM_SET, cut_for_s=2.0)
    code, _out, _err, msg = invoke("upload", str(cfg), "--connect", relay.url, "--yes", "--json",
                                   "--timeout", "1")  # fmt: skip
    res = json.loads(_out)
    assert code == 10  # LinkTimeout
    # Normally the cut PARAM_SET is TRJ_K_ROLL's first (5 written); if a loaded machine made an
    # earlier write re-send, the 6th PARAM_SET is that re-send and one fewer is confirmed.
    k = len(res["written"])
    assert k in (4, 5) and res["written"] == WRITE_ORDER[:k]
    assert res["unconfirmed"] == [WRITE_ORDER[k]]  # applied by the peer, its echo was cut
    assert f"wrote {k} of 18 ({', '.join(WRITE_ORDER[:k])})" in msg
    assert res["rolled_back"] is True and res["verified"] is False
    assert peer.dump() == before  # nothing lost
    backup = {e.name: e.value for e in paramfile.read(res["backup_path"])}
    assert all(peer.dump()[n] == v for n, v in backup.items())


def test_permanent_cut_without_rollback_then_restore(param_server, udp_relay, cfg):
    peer = param_server()
    before = peer.dump()
    relay = udp_relay(peer.port, cut_at=3, cut_msgid=PARAM_SET, cut_for_s=None)
    code, out, _e, msg = invoke("upload", str(cfg), "--connect", relay.url, "--yes", "--json",
                                "--no-rollback", "--timeout", "0.5")  # fmt: skip
    res = json.loads(out)
    assert code == 10 and res["rolled_back"] is False
    k = len(res["written"])  # 2, or 1 if an earlier write was re-sent (see the test above)
    assert k in (1, 2) and res["written"] == WRITE_ORDER[:k]
    assert res["unconfirmed"] == [WRITE_ORDER[k]]
    assert f"--restore {res['backup_path']}" in msg
    changed = peer.dump()
    assert changed["TRJ_K_F"] == 2.5 and changed[WRITE_ORDER[k]] != before[WRITE_ORDER[k]]
    code, back, msg = upload_json("--restore", res["backup_path"], "--connect", peer.url)
    assert code == 0 and back["verified"], msg
    assert peer.dump() == before


def test_peer_quirk_only_exact_target_and_no_reply_for_unknown_or_wrong_type(param_server):
    """What the real peer does, so that the fake link keeps behaving like it."""
    from quadtune.mavlink.link import MavutilLink
    from quadtune.mavlink.params import INT32, connect, decode, encode

    peer = param_server()
    link = MavutilLink(peer.url)
    try:
        s = connect(link, scaled_s(3.0))
        assert (s.target.system, s.target.component) == (1, 1)

        def reply_to(system, component, name, raw, ptype):
            link.send_set(system, component, name, raw, ptype)
            return s.recv(0.3)  # loopback answers in ~1 ms; 0.3 s of silence means "no reply"

        assert reply_to(1, 0, "TRJ_K_F", encode(3.0, REAL32), REAL32) is None  # broadcast comp
        assert reply_to(0, 0, "TRJ_K_F", encode(3.0, REAL32), REAL32) is None  # broadcast sys
        assert reply_to(1, 1, "NO_SUCH", encode(3.0, REAL32), REAL32) is None
        assert reply_to(1, 1, "TRJ_K_F", encode(3, INT32), INT32) is None  # wrong type
        pv = reply_to(1, 1, "TRJ_DIR", encode(-7, INT32), INT32)
        assert (
            pv is not None
            and decode(pv.raw, INT32) == -7
            and math.isnan(struct.unpack("<f", pv.raw)[0])
        )  # bytewise: -7 is a NaN pattern as a float
    finally:
        link.close()
    assert peer.dump()["TRJ_K_F"] == 1.0 and peer.dump()["TRJ_DIR"] == -7
