"""analyze on a circle flown through ``quadtune sitl`` (PX4-like position control) over UDP.

A plain pymavlink client arms, takes off to 1 m (AUTO_TAKEOFF, then HOLD), streams the circle
of ``sih_circle.yaml`` as position setpoints (OFFBOARD, clockwise, 3 laps from the circle point
nearest the vehicle), then lands (AUTO_LAND). ``analyze --config`` with no ``--window`` must
find three laps and a steady headline within 10 % of the RMS over the commanded lap window.

Time: about 15-45 s (one subprocess start, ~45 s of flight at 4x; longer on a busy machine).
"""

from __future__ import annotations

import json
import math

import pytest
from helpers.sitl_client import ROOT, SitlProcess, Streamer, hold_setpoint, sim_time_s, wait_sim
from typer.testing import CliRunner

from quadtune.cli import app

SPEED = 4.0
SIH = ROOT / "configs" / "sih_circle.yaml"
CENTRE, RADIUS, HEIGHT, SPEED_M_S = (-0.65, 0.6), 0.4, 0.85, 0.3
LAPS = 3
ARM, TAKEOFF, LAND = 400, 22, 21
AUTO, OFFBOARD, LOITER, LAND_SUB = 4, 6, 3, 6
ACCEPTED = 0


def _circle_streamer(off, t_start: list[float]) -> Streamer:
    """Clockwise (seen from above) from the west point, at 0.3 m/s, for LAPS laps, then hold."""
    period = 2 * math.pi * RADIUS / SPEED_M_S

    def send() -> None:
        t = 0.0 if not t_start else min(max(sim_time_s(off) - t_start[0], 0.0), LAPS * period)
        phi = math.pi - SPEED_M_S / RADIUS * t  # map angle from east, decreasing: clockwise
        north = CENTRE[0] + RADIUS * math.sin(phi)
        east = CENTRE[1] + RADIUS * math.cos(phi)
        hold_setpoint(off, north, east, -HEIGHT)

    return Streamer(send, 0.01)


def test_sitl_circle_flight_laps_and_steady_headline(tmp_path) -> None:
    # an ideal estimate: this checks the laps and the steady window, not the estimator's wander
    p = SitlProcess(tmp_path, "--speed", f"{SPEED:g}", "--estimator", "ideal")
    try:
        off = p.offboard
        off.wait(lambda c: "HEARTBEAT" in c.latest, 10.0, "a heartbeat")
        assert off.command(ARM, 1) == ACCEPTED
        assert off.command(TAKEOFF, 0, 0, 0, math.nan, 0, 0, 1.0) == ACCEPTED
        off.wait(lambda c: c.mode() == (AUTO, LOITER), 20.0, "HOLD after the takeoff")
        t_start: list[float] = []
        stream = _circle_streamer(off, t_start)
        wait_sim(off, 1.5)  # PX4: stream for more than a second before asking
        assert off.set_mode(OFFBOARD) == ACCEPTED
        off.wait(lambda c: c.mode() == (OFFBOARD, 0), 3.0, "OFFBOARD")
        wait_sim(off, 5.0)  # settle on the start point (and at 0.85 m), then the laps
        off.pump()
        t_start.append(sim_time_s(off))
        period = 2 * math.pi * RADIUS / SPEED_M_S
        # PX4's position loop trails a moving position setpoint by about v / MPC_XY_P (0.3 m
        # here): 3 s of hold at the end let the vehicle finish its third lap
        wait_sim(off, LAPS * period + 3.0, timeout_s=60.0)
        assert off.command(LAND) == ACCEPTED
        stream.stop()
        off.wait(lambda c: c.mode() == (AUTO, LAND_SUB), 3.0, "AUTO_LAND")
        off.wait(lambda c: not c.armed(), 30.0, "disarmed after landing")
        code, doc = p.stop()
    finally:
        p.kill()
    assert code == 0
    ulog = doc["ulog"]
    res = CliRunner().invoke(app, ["analyze", ulog, "--config", str(SIH), "--json"])
    assert res.exit_code == 0, res.output
    found = json.loads(res.stdout)
    assert found["tracking_interval"]["mode"] == "OFFBOARD"
    assert found["direction"]["flown"] == "as_configured"
    assert sum(lap["complete"] for lap in found["laps"]) == LAPS
    # the commanded lap window in log time: from 5 s after the switch to OFFBOARD
    offboard = next(s for s in found["segments"] if s["mode"] == "OFFBOARD")
    w0 = offboard["t0_s"] + 5.0
    lap_window = f"{w0:.2f}:{w0 + LAPS * period:.2f}"
    by_hand = CliRunner().invoke(
        app, ["analyze", ulog, "--config", str(SIH), "--json", "--window", lap_window]
    )
    assert by_hand.exit_code == 0, by_hand.output
    manual = json.loads(by_hand.stdout)
    assert found["headline"]["rms_xy_m"] == pytest.approx(manual["rms_xy_m"], rel=0.10)
    # the stand-in holds altitude to about half a millimetre RMS; the steady part also holds the
    # hover before and after the laps, whose start and stop move z by a millimetre or so: 10 %
    # of such a number is below what the comparison can mean, so 2 mm absolute there
    assert found["headline"]["rms_z_m"] == pytest.approx(manual["rms_z_m"], rel=0.10, abs=0.002)
    assert found["headline"]["part"] == "steady"
    assert found["max_z_m"] > found["headline"]["max_z_m"]  # take-off and landing left out
