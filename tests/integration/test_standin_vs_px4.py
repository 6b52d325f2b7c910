"""The stand-in (``quadtune sitl``) flies like real PX4 SITL (SIH): one scripted flight on both.

The flight (tests/helpers/scripted_flight.py, a plain pymavlink client, no quadtune code in the
loop): pre-stream, OFFBOARD, arm, position-setpoint climb to 1 m, hover, off-board loss for
2.5 s (PX4 fails over to POSCTL) and resumption (PX4 re-enters OFFBOARD by itself), a HOLD
request (refused in flight: ACCEPTED, then TEMPORARILY_REJECTED), AUTO_LAND, disarm (the mode
reads OFFBOARD again). Compared:
- the sequence of (mode, armed) in HEARTBEAT and every COMMAND_ACK (PX4 acks DO_SET_MODE
  twice): must be equal;
- estimate minus truth while armed (LOCAL_POSITION_NED against HIL_STATE_QUATERNION on the
  truth port, frames aligned on the ground): the horizontal wander and the horizontal
  velocity error's RMS within a factor 1.5, the horizontal total (mostly the take-off offset,
  random per flight) of each within PX4's measured spread; the vertical ones within a
  factor 2 (PX4's own vertical RMS varies 0.068-0.156 m between flights, a factor 2.3, more
  on a loaded machine; the stand-in's, about 0.09 m, sits in the middle);
- both ULogs hold ``vehicle_local_position_groundtruth`` beside the estimate.
With ``run-sih --stock`` against ``sitl --setup stock``, HOLD is granted in flight: the mode
sequences and acks must be equal too (the stock EKF2's baro drift is not modelled, so its
error is not compared).
"""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest
from helpers.px4_sitl import ROOT
from helpers.scripted_flight import ScriptedFlight, error_stats, fly_script

pytestmark = [pytest.mark.px4, pytest.mark.slow]
FACTOR = 1.5
FACTOR_VERTICAL = 2.0
#: The horizontal RMS of estimate - truth while armed is mostly the offset the estimate jumps to
#: at take-off, which PX4 draws anew on each flight (0.085-0.255 m measured over flights): one
#: PX4 flight against one stand-in flight is compared by that spread, not by a factor.
TAKEOFF_SPREAD_M = (0.05, 0.30)


def fly_stand_in(tmp_path, *args: str):
    flight = ScriptedFlight()
    cmd = [
        sys.executable, "-m", "quadtune.cli", "sitl", "sih_circle", "--out", str(tmp_path),
        "--offboard-local", "127.0.0.1:0", "--gcs-local", "127.0.0.1:0",
        "--offboard-port", str(flight.offboard_port), "--gcs-port", "9",  # discard
        "--truth-port", str(flight.truth_port), *args,
    ]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        trace = flight.fly()
    finally:
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err.decode()[-2000:]
    return trace, sorted(tmp_path.glob("*.ulg"))


def topics(path) -> set[str]:
    from pyulog import ULog

    return {d.name for d in ULog(str(path)).data_list}


def test_the_same_flight_on_px4_and_the_stand_in(px4_sitl, tmp_path):
    px4 = px4_sitl()
    try:
        real = fly_script(px4.offboard_url, px4.truth_port)
    finally:
        px4.stop()
    stand_in, ulogs = fly_stand_in(tmp_path / "standin")

    assert stand_in.mode_sequence() == real.mode_sequence()
    assert real.hold_acks == stand_in.hold_acks == [0, 1]  # ACCEPTED, TEMPORARILY_REJECTED
    assert stand_in.acks == real.acks

    r, s = error_stats(real), error_stats(stand_in)
    shown = {k: (round(r[k], 3), round(s[k], 3)) for k in r}
    print("estimate - truth (PX4, stand-in):", shown)
    for key, factor in (
        ("horiz_rms_m", FACTOR),
        ("vel_horiz_rms_m_s", FACTOR),
        ("vert_total_rms_m", FACTOR_VERTICAL),
        ("vel_vert_rms_m_s", FACTOR_VERTICAL),
    ):
        assert 1 / factor <= s[key] / r[key] <= factor, f"{key} (PX4, stand-in): {shown}"
    # the total horizontal error is mostly the take-off offset, drawn anew on each flight
    lo, hi = TAKEOFF_SPREAD_M
    for name, stats in (("PX4", r), ("stand-in", s)):
        assert lo <= stats["horiz_total_rms_m"] <= hi, f"{name} horiz_total_rms_m: {shown}"

    for log in (px4.flight_logs()[-1], ulogs[-1]):
        assert {"vehicle_local_position", "vehicle_local_position_groundtruth"} <= topics(log)


def test_the_same_flight_on_stock_px4_and_the_stand_ins_stock_setup(px4_sitl, tmp_path):
    px4 = px4_sitl(stock=True)
    try:
        real = fly_script(px4.offboard_url, px4.truth_port)
    finally:
        px4.stop()
    stand_in, _ulogs = fly_stand_in(tmp_path / "standin", "--setup", "stock")
    assert stand_in.mode_sequence() == real.mode_sequence()
    assert real.hold_acks == stand_in.hold_acks == [0, 0]  # HOLD granted in flight
    assert stand_in.acks == real.acks
