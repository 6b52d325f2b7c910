"""``quadtune sitl`` over real UDP, with plain pymavlink clients on the off-board and GCS ports.

One long run walks through what an off-board client meets on PX4: heartbeat, parameters,
message intervals, arm, takeoff, hold, OFFBOARD refused without a stream and accepted with one,
offboard loss -> HOLD after COM_OF_LOSS_T, a takeover from the GCS link, land, disarm; then
SIGINT, and ``quadtune analyze`` reads the ULog. A second, short run checks the command-line
faults (position dropout, pilot takeover, latency) and ``--duration``.

Time: about 15 s (two subprocess starts of ~3 s each, ~45 s of flight at 4x).
"""

from __future__ import annotations

import json
import math
import struct
import time

import pytest
from helpers.sitl_client import ROOT, SitlProcess, Streamer, hold_setpoint, sim_time_s, wait_sim
from typer.testing import CliRunner

from quadtune.cli import app

SPEED = 4.0
SIH = ROOT / "configs" / "sih_circle.yaml"
ARM, TAKEOFF, LAND, SET_INTERVAL = 400, 22, 21, 511
POSCTL, AUTO, OFFBOARD, LOITER, LAND_SUB = 3, 4, 6, 3, 6
ACCEPTED, TEMPORARILY_REJECTED, DENIED = 0, 1, 2


def set_param(c, name: str, value: float) -> float:
    """PARAM_SET (REAL32); the value the vehicle echoes."""
    c.pump()
    c.latest.pop("PARAM_VALUE", None)
    c.conn.mav.param_set_send(1, 1, name.encode(), value, 9)
    c.wait(lambda k: getattr(k.latest.get("PARAM_VALUE"), "param_id", "") == name, 3.0, name)
    return float(c.latest["PARAM_VALUE"].param_value)


def read_param(c, name: str) -> float:
    c.pump()
    c.latest.pop("PARAM_VALUE", None)
    c.conn.mav.param_request_read_send(1, 1, name.encode(), -1)
    c.wait(lambda k: getattr(k.latest.get("PARAM_VALUE"), "param_id", "") == name, 3.0, name)
    return float(c.latest["PARAM_VALUE"].param_value)


@pytest.fixture
def sitl(tmp_path):
    procs: list[SitlProcess] = []

    def start(*args: str) -> SitlProcess:
        procs.append(SitlProcess(tmp_path, "--speed", f"{SPEED:g}", *args))
        return procs[-1]

    yield start
    for p in procs:
        p.kill()


def _takeoff_and_hold(off) -> None:
    assert off.command(ARM, 1) == ACCEPTED
    assert off.command(TAKEOFF, 0, 0, 0, math.nan, 0, 0, 1.0) == ACCEPTED
    off.wait(  # it boots in HOLD: wait for the climb too
        lambda c: c.mode() == (AUTO, LOITER) and c.latest["LOCAL_POSITION_NED"].z < -0.8,
        20.0,
        "HOLD after the takeoff",
    )
    z = off.latest["LOCAL_POSITION_NED"].z
    assert abs(z + 1.0) < 0.15  # 1 m up, within the takeoff's overshoot
    off.wait(lambda c: c.latest["EXTENDED_SYS_STATE"].landed_state == 2, 3.0, "in air")


def _engage(off) -> Streamer:
    lp = off.latest["LOCAL_POSITION_NED"]
    s = Streamer(lambda: hold_setpoint(off, lp.x, lp.y, lp.z), 0.01)
    wait_sim(off, 1.5)  # PX4: stream for more than a second before asking
    assert off.set_mode(OFFBOARD) == ACCEPTED
    off.wait(lambda c: c.mode() == (OFFBOARD, 0), 3.0, "OFFBOARD in the heartbeat")
    return s


def test_a_flight_through_every_mode_rule(sitl, tmp_path):
    p = sitl("--estimator", "ideal")  # the estimate is the truth: exact heights, trim
    off, gcs = p.offboard, p.gcs
    off.wait(lambda c: "HEARTBEAT" in c.latest, 10.0, "a heartbeat")
    gcs.wait(lambda c: "HEARTBEAT" in c.latest, 10.0, "a heartbeat on the GCS link")
    hb = off.latest["HEARTBEAT"]
    assert (hb.type, hb.autopilot, off.mode(), off.armed()) == (2, 12, (AUTO, LOITER), False)
    assert read_param(off, "MPC_THR_HOVER") == pytest.approx(0.5)
    assert read_param(off, "COM_OF_LOSS_T") == pytest.approx(1.0)
    assert set_param(gcs, "MC_ROLL_P", 5.0) == 5.0  # accepted: applies at once
    assert set_param(gcs, "MPC_THR_HOVER", 0.95) == pytest.approx(0.5)  # refused: > 0.8
    gcs.conn.mav.statustext_send(6, b"hello from the ground")  # forwarded, as PX4 SITL does
    off.wait(lambda c: "STATUSTEXT" in c.latest, 3.0, "the forwarded STATUSTEXT")
    assert off.latest["STATUSTEXT"].get_srcSystem() == 255

    # HEARTBEAT honours SET_MESSAGE_INTERVAL (10 Hz of simulated time; the default is 1 Hz)
    assert off.command(SET_INTERVAL, 0, 100_000) == ACCEPTED
    off.pump()
    t0, wall0 = sim_time_s(off), time.monotonic()
    off.recording = {"HEARTBEAT"}
    wait_sim(off, 2.0)
    assert len(off.seen) / (sim_time_s(off) - t0) > 6.0  # 10 expected, ~20 % slack for jitter
    # simulated timestamps: time_boot_ms runs faster than the wall clock (4x if the machine
    # keeps up; a shared, busy machine may not, hence the low bound)
    assert 1.3 < (sim_time_s(off) - t0) / (time.monotonic() - wall0) < 1.5 * SPEED

    _takeoff_and_hold(off)
    assert off.set_mode(OFFBOARD) == TEMPORARILY_REJECTED  # armed, no setpoints yet
    stream = _engage(off)
    stream.stop()
    off.pump()
    t_stop = sim_time_s(off)
    off.wait(lambda c: c.mode() == (POSCTL, 0), 10.0, "POSCTL after offboard loss")
    # COM_OF_LOSS_T = 1 s after the last setpoint; the client's clock is the newest telemetry
    # (30-50 Hz) and POSCTL (COM_OBL_RC_ACT 0) shows in the next HEARTBEAT (10 Hz, as asked)
    assert 0.9 <= sim_time_s(off) - t_stop <= 1.6
    lp = off.latest["LOCAL_POSITION_NED"]
    stream = Streamer(lambda: hold_setpoint(off, lp.x, lp.y, lp.z), 0.01)
    off.wait(lambda c: c.mode() == (OFFBOARD, 0), 5.0, "OFFBOARD again by itself, as PX4")

    # in flight, without RC, POSCTL and HOLD are not available (run-sih's default setup)
    assert gcs.set_mode(POSCTL) == TEMPORARILY_REJECTED
    assert gcs.set_mode(AUTO, LOITER) == TEMPORARILY_REJECTED
    wait_sim(off, 0.5)
    assert off.mode() == (OFFBOARD, 0)
    stream.stop()
    off.wait(lambda c: c.mode() == (POSCTL, 0), 10.0, "POSCTL after offboard loss")
    wait_sim(off, 8.0)  # a hover long enough for trim's detector (5 s and more)

    assert off.command(LAND) == ACCEPTED
    off.wait(lambda c: c.mode() == (AUTO, LAND_SUB), 3.0, "AUTO_LAND")
    off.wait(lambda c: not c.armed(), 20.0, "disarmed after landing")
    assert off.latest["EXTENDED_SYS_STATE"].landed_state == 1

    code, doc = p.stop()
    assert code == 0 and doc["stop_reason"] == "interrupted" and doc["exit_code"] == 0
    texts = [e["text"] for e in doc["events"]]
    lost = next(e for e in doc["events"] if e["text"].startswith("offboard setpoints lost"))
    assert (
        "switching to OFFBOARD is currently not available: no offboard signal "
        "(from offboard link)" in texts
    )
    assert any(t.startswith("switching to POSCTL is currently not available") for t in texts)
    assert lost and "disarmed after landing" in texts
    changes = [(c["name"], c["old"], c["new"], c["link"]) for c in doc["param_changes"]]
    assert changes == [("MC_ROLL_P", 4.0, 5.0, "gcs")]

    r = CliRunner().invoke(app, ["analyze", doc["ulog"], "--json"])
    assert r.exit_code == 0, r.output
    modes = [s["mode"] for s in json.loads(r.stdout)["segments"]]
    for m in ("AUTO_TAKEOFF", "AUTO_LOITER", "OFFBOARD", "POSCTL", "AUTO_LAND"):
        assert m in modes
    # trim finds the true hover thrust, 9.80665 N of 4 x 5 N: steady hover holds exactly
    # weight / max thrust; 0.003 leaves room for the window catching the end of a transient
    r = CliRunner().invoke(app, ["trim", doc["ulog"], "--config", str(SIH), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["hover_thrust"] == pytest.approx(9.80665 / 20.0, abs=0.003)


def test_command_line_faults_and_duration(sitl):
    p = sitl("--drop-position", "3:4", "--takeover-at", "5", "--latency-ms", "40",
             "--duration", "7", "--set", "sitl.px4.MC_ROLL_P=4", "--odometry-hz", "20")  # fmt: skip
    off = p.offboard
    off.wait(lambda c: "HEARTBEAT" in c.latest, 10.0, "a heartbeat")
    assert read_param(off, "MC_ROLL_P") == pytest.approx(4.0)  # --set reaches the parameters
    t0 = time.monotonic()
    assert off.command(TAKEOFF, 0, 0, 0, math.nan, 0, 0, 1.0) == ACCEPTED
    assert time.monotonic() - t0 >= 0.08  # 40 ms each way
    assert off.command(ARM, 1) == ACCEPTED
    off.recording = {"LOCAL_POSITION_NED", "ATTITUDE_QUATERNION", "ODOMETRY"}
    off.wait(lambda c: p.proc.poll() is not None, 30.0, "the end of --duration")
    code, doc = p.wait_exit(10.0)
    assert (
        code == 0
        and doc["stop_reason"] == "duration"
        and doc["sim_s"] == pytest.approx(7, abs=0.01)
    )
    pos_ms = [m.time_boot_ms for _, m in off.seen if m.get_type() == "LOCAL_POSITION_NED"]
    att_ms = [m.time_boot_ms for _, m in off.seen if m.get_type() == "ATTITUDE_QUATERNION"]
    assert not any(3000 <= t < 4000 for t in pos_ms) and any(t >= 4000 for t in pos_ms)
    assert any(3000 <= t < 4000 for t in att_ms)  # only the position stream drops
    odo_us = [m.time_usec for _, m in off.seen if m.get_type() == "ODOMETRY"]
    assert len(odo_us) > 50 and not any(3e6 <= t < 4e6 for t in odo_us)
    takeover = [e for e in doc["events"] if "pilot takeover" in e["text"]]
    assert takeover and takeover[0]["t_s"] == pytest.approx(5.0, abs=0.01)


def test_bad_options_are_one_error_line(tmp_path):
    r = CliRunner().invoke(app, ["sitl", "sih_circle", "--out", str(tmp_path), "--speed", "0"])
    assert r.exit_code == 2 and r.stderr.startswith("error: --speed")
    r = CliRunner().invoke(app, ["sitl", "sih_circle", "--drop-position", "5"])
    assert r.exit_code == 2 and "--drop-position" in r.stderr
    for option, value in (("--setup", "indoor"), ("--estimator", "kalman"),
                          ("--gcs-port", "70000")):  # fmt: skip
        r = CliRunner().invoke(app, ["sitl", "sih_circle", "--out", str(tmp_path), option, value])
        assert r.exit_code == 2 and r.stderr.startswith(f"error: {option}"), r.stderr
    blocker = tmp_path / "file"
    blocker.write_text("")
    r = CliRunner().invoke(app, ["sitl", "sih_circle", "--out", str(blocker / "x")])
    assert r.exit_code == 2 and r.stderr.startswith("error: --out")
    assert struct.calcsize("<f") == 4
