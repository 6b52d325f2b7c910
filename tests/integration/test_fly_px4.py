"""``quadtune fly`` on a real PX4 SITL (SIH quadrotor), through the real CLI, nothing helping it.

Each test boots its own PX4 (``px4_sitl`` fixture: its own instance and ports, stopped by PID)
with run-sih's default EKF2 setup, where HOLD and POSCTL are refused in flight. What PX4 did is
read from PX4's own ULog with pyulog, independently of quadtune: ``vehicle_status`` for the
modes and arming, ``offboard_control_mode`` (published by PX4's MAVLink receiver for every
setpoint it receives; logged at about 10 Hz, so times are good to about 0.1 s) for the setpoint
stream.

Tolerances: these tests check behaviour; tracking numbers against targets are measured by
``benchmarks/bench_fly_px4.py``. A flight "tracks" here if its steady cross-track RMS by the
estimate is below 0.25 m (the EKF alone wanders about 0.3 m) and it keeps 80 % of v_ref.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers.fly_process import ROOT, FlyProcess

pytestmark = [pytest.mark.px4, pytest.mark.slow]

CONFIG = ROOT / "configs" / "sih_circle.yaml"
OFFBOARD, AUTO_LOITER, AUTO_LAND = 14, 4, 18  # vehicle_status.nav_state
ARMED = 2  # vehicle_status.arming_state
FLIGHT_TIMEOUT_S = 300.0  # a hang guard only: boot-to-landing takes about 60 s idle


class PxLog:
    """What PX4's own ULog says about modes, arming and the off-board setpoint stream."""

    def __init__(self, path: Path) -> None:
        from pyulog import ULog

        u = ULog(str(path), ["vehicle_status", "offboard_control_mode", "trajectory_setpoint"])
        self.start_s = u.start_timestamp / 1e6
        st = u.get_dataset("vehicle_status").data
        self.status_t_s = st["timestamp"] / 1e6
        self.nav = st["nav_state"].astype(int)
        self.armed = st["arming_state"].astype(int) == ARMED
        names = {d.name for d in u.data_list}
        ocm = (
            u.get_dataset("offboard_control_mode").data
            if "offboard_control_mode" in names
            else None
        )
        self.setpoint_t_s = ocm["timestamp"] / 1e6 if ocm is not None else np.zeros(0)
        ts = u.get_dataset("trajectory_setpoint").data
        self.traj_t_s, self.traj_vx = ts["timestamp"] / 1e6, ts["velocity[0]"]

    def nav_at(self, t_s: np.ndarray) -> np.ndarray:
        i = np.clip(np.searchsorted(self.status_t_s, t_s, side="right") - 1, 0, len(self.nav) - 1)
        return self.nav[i]

    def first_velocity_setpoint_in_offboard_s(self) -> float:
        """When position + velocity setpoints start in OFFBOARD (fly's take-off sends positions
        only), in seconds since the log's start, as analyze counts time."""
        m = np.isfinite(self.traj_vx) & (self.nav_at(self.traj_t_s) == OFFBOARD)
        return float(self.traj_t_s[np.flatnonzero(m)[0]]) - self.start_s

    def first_change_from_offboard(self, after_s: float) -> tuple[float, int]:
        """(time, nav_state) of the first armed change out of OFFBOARD after ``after_s``."""
        for i in range(1, len(self.nav)):
            t = self.status_t_s[i]
            if t > after_s and self.nav[i - 1] == OFFBOARD and self.nav[i] != OFFBOARD:
                return float(t), int(self.nav[i])
        raise AssertionError(f"no change out of OFFBOARD after {after_s:.2f} s: {self.modes()}")

    def offboard_again_while_armed(self, after_s: float) -> bool:
        m = (self.status_t_s > after_s) & self.armed & (self.nav == OFFBOARD)
        return bool(m.any())

    def last_setpoint_s(self) -> float:
        return float(self.setpoint_t_s[-1])

    def modes(self) -> list[tuple[float, int, bool]]:
        keep = np.r_[True, np.diff(self.nav) != 0] | np.r_[True, np.diff(self.armed) != 0]
        return [
            (round(float(t), 2), int(n), bool(a))
            for t, n, a in zip(self.status_t_s[keep], self.nav[keep], self.armed[keep], strict=True)
        ]


def _flight_log(px4: Any) -> Path:
    """PX4's ULog of the flight: the largest one it wrote (one per arm -> disarm)."""
    logs = px4.logs()
    assert logs, f"PX4 wrote no log:\n{px4.console_text()[-2000:]}"
    return max(logs, key=lambda p: p.stat().st_size)


def _cli(*args: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "quadtune.cli", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


def _ground_station(px4: Any) -> Any:
    """A pymavlink ground station on PX4's GCS link, once PX4's heartbeat has arrived."""
    import os

    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    gcs = mavutil.mavlink_connection(px4.gcs_url, source_system=255, source_component=190)
    assert gcs.wait_heartbeat(timeout=30), "no heartbeat on the ground-station link"
    return gcs


def _set_mode_from_gcs(gcs: Any, px4: Any, main: int, sub: int = 0) -> None:
    gcs.mav.command_long_send(px4.system_id, 1, 176, 0, 1, main, sub, 0, 0, 0, 0)


def _tracks(doc: dict[str, Any]) -> None:
    steady = doc["tracking"]["steady"]
    assert steady["samples"] > 500, doc["tracking"]
    assert steady["rms_xy_m"] < 0.25, doc["tracking"]
    assert steady["rms_z_m"] < 0.25, doc["tracking"]
    assert steady["speed_frac_of_v_ref"] > 0.8, doc["tracking"]


def test_takeoff_circle_and_landing_then_analyze_and_trim_on_px4s_log(px4_sitl, tmp_path):
    """Out of the box: take-off in OFFBOARD, the circle, the hand-over (HOLD refused -> AUTO_LAND),
    landing; then analyze and trim read PX4's own log."""
    px4 = px4_sitl()
    fly = FlyProcess(
        CONFIG, px4.offboard_url, tmp_path / "fly.ulg",
        "--takeoff", "0.85", "--duration", "30", "--land",
    )  # fmt: skip
    code, doc = fly.result(FLIGHT_TIMEOUT_S)
    assert code == 0, fly.stderr()
    assert doc["stop_reason"] == "duration"
    assert doc["simulator_evidence"] == "SYS_HITL=0, SENS_EN_GPSSIM=1"
    assert doc["on_stop"]["asked"] == "hold"
    asked = [(r["mode"], r["granted"]) for r in doc["on_stop"]["requests"]]
    assert asked == [("AUTO_LOITER", False), ("AUTO_LAND", True)], doc["on_stop"]
    assert doc["on_stop"]["granted"] == "AUTO_LAND" and doc["landed"] is True
    _tracks(doc)
    assert all(line.startswith(("note: ", "warning: ")) for line in fly.err), fly.stderr()
    px4.stop()  # closes PX4's log
    log = _flight_log(px4)
    px = PxLog(log)
    t_land, nav = px.first_change_from_offboard(0.0)
    assert nav == AUTO_LAND, px.modes()
    assert px.last_setpoint_s() <= t_land + 0.3, (px.last_setpoint_s(), t_land)
    assert not px.offboard_again_while_armed(t_land), px.modes()

    res = _cli("analyze", str(log), "--config", str(CONFIG), "--json")
    assert res.returncode == 0, res.stderr
    an = json.loads(res.stdout)
    assert an["headline"]["rms_xy_m"] < 0.3, an["headline"]
    # the 0.3 m/s circle is level flight at 1.3 deg of tilt (v^2 / r = 0.23 m/s^2): the hover
    # thrust shows through it once the hover detector lets the speed and the EKF's wander in
    loose = ("--max-speed", "0.8", "--max-rate", "60", "--max-thrust-std", "0.1")
    res = _cli("trim", str(log), *loose, "--json")
    assert res.returncode == 0, res.stderr
    tr = json.loads(res.stdout)
    lo, hi = tr["hover_thrust_ci"]  # SIH's true hover thrust, 9.80665 / 20, inside the interval
    assert lo <= 0.490 <= hi and abs(tr["hover_thrust"] - 0.490) < 0.05, tr


def test_stock_px4_baseline_flies_the_same_circle(px4_sitl, tmp_path):
    px4 = px4_sitl()
    fly = FlyProcess(
        CONFIG, px4.offboard_url, tmp_path / "base.ulg",
        "--takeoff", "0.85", "--duration", "20", "--baseline", "px4-position", "--land",
    )  # fmt: skip
    code, doc = fly.result(FLIGHT_TIMEOUT_S)
    assert code == 0, fly.stderr()
    assert doc["baseline"] == "px4-position" and doc["landed"] is True
    assert doc["tracking"]["steady"]["rms_xy_m"] < 0.5, doc["tracking"]
    px4.stop()
    log = _flight_log(px4)
    # analyze finds the flown trajectory in PX4's own log: from the first setpoint that moves
    # along the circle, not the take-off (within 0.5 s, PX4 logs the setpoint at 5-50 Hz)
    t0 = PxLog(log).first_velocity_setpoint_in_offboard_s()
    res = _cli("analyze", str(log), "--config", str(CONFIG), "--json")
    assert res.returncode == 0, res.stderr
    an = json.loads(res.stdout)
    assert an["tracked"]["source"] == "setpoint", an["tracked"]
    assert abs(an["tracked"]["window_s"][0] - t0) < 0.5, (an["tracked"], t0)
    assert an["headline"]["window_s"][0] >= an["tracked"]["window_s"][0] - 1e-6


def test_live_gains_through_px4s_ground_station_link_then_a_land_from_there_ends_fly(
    px4_sitl, tmp_path
):
    """TRJ_* gains uploaded to component 191 through PX4's forwarding take effect at once; a
    Land from the ground station ends fly with exit 12: no setpoint more than 0.2 s (plus the
    log's 0.1 s resolution) after the change, and no OFFBOARD again while armed."""
    px4 = px4_sitl()
    fly = FlyProcess(CONFIG, px4.offboard_url, tmp_path / "fly.ulg", "--takeoff", "0.85")
    fly.wait_for("engaged", FLIGHT_TIMEOUT_S)
    up = _cli(
        "upload", str(CONFIG), "--connect", px4.gcs_url, "--component", "191",
        "--allow-armed", "--yes", "--backup", str(tmp_path / "live.params"),
        "--set", "gains.k_f=3.5", "--set", "gains.alpha_f=3.5", "--json",
    )  # fmt: skip
    assert up.returncode == 0, up.stderr
    assert json.loads(up.stdout)["target"]["component"] == 191
    fly.wait_for("parameter TRJ_", 30.0)
    time.sleep(3.0)
    gcs = _ground_station(px4)
    try:
        _set_mode_from_gcs(gcs, px4, 4, 6)  # AUTO_LAND
        code, doc = fly.result(FLIGHT_TIMEOUT_S)
    finally:
        gcs.close()
    assert code == 12, fly.stderr()
    assert doc["stop_reason"] == "mode_change" and doc["mode_at_stop"] == "AUTO_LAND"
    assert doc["on_stop"]["requests"] == [], doc["on_stop"]
    changed = {c["name"]: c["new"] for c in doc["param_changes"] if c["accepted"]}
    assert changed.get("TRJ_K_F") == pytest.approx(3.5), doc["param_changes"]
    assert doc["gains_at_stop"]["k_f"] == pytest.approx(3.5)
    # PX4 lands by itself; its log closes at disarm
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline and len(px4.logs()) == 0:
        time.sleep(0.5)
    time.sleep(12.0)
    px4.stop()
    px = PxLog(_flight_log(px4))
    t_change, nav = px.first_change_from_offboard(0.0)
    assert nav == AUTO_LAND, px.modes()
    assert px.last_setpoint_s() <= t_change + 0.3, (px.last_setpoint_s(), t_change)
    assert not px.offboard_again_while_armed(t_change), px.modes()


def test_ctrl_c_hands_over_within_half_a_second_of_the_last_setpoint(px4_sitl, tmp_path):
    px4 = px4_sitl()
    fly = FlyProcess(CONFIG, px4.offboard_url, tmp_path / "fly.ulg", "--takeoff", "0.85")
    fly.wait_for("engaged", FLIGHT_TIMEOUT_S)
    time.sleep(3.0)
    fly.proc.send_signal(signal.SIGINT)
    code, doc = fly.result(FLIGHT_TIMEOUT_S)
    assert code == 130, fly.stderr()
    assert doc["stop_reason"] == "interrupted"
    assert doc["on_stop"]["granted"] == "AUTO_LAND", doc["on_stop"]
    time.sleep(15.0)  # AUTO_LAND takes it down and PX4 disarms and closes its log
    px4.stop()
    px = PxLog(_flight_log(px4))
    t_out, nav = px.first_change_from_offboard(0.0)
    assert nav == AUTO_LAND, px.modes()
    assert t_out <= px.last_setpoint_s() + 0.5, (t_out, px.last_setpoint_s())
    assert not px.offboard_again_while_armed(t_out), px.modes()


def test_upload_writes_an_existing_px4_parameter_and_reads_it_back(px4_sitl, tmp_path):
    """Stock PX4 has no TRJ_* parameters: the stock map writes only PX4's own (the trim)."""
    px4 = px4_sitl()
    stock_map = ROOT / "configs" / "px4_stock_params.yaml"
    args = ("--map", str(stock_map), "--connect", px4.gcs_url, "--json")
    res = _cli(
        "upload", str(CONFIG), *args, "--yes", "--set", "trim.hover_thrust=0.49",
        "--backup", str(tmp_path / "before.params"),
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["written"] == ["MPC_THR_HOVER"] and doc["verified"] is True, doc
    assert [(c["old"], c["new"]) for c in doc["changes"]] == [(0.5, pytest.approx(0.49))]
    assert "MPC_THR_HOVER\t0.5\t" in (tmp_path / "before.params").read_text()
    again = _cli("upload", str(CONFIG), *args, "--dry-run", "--set", "trim.hover_thrust=0.49")
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)["unchanged"] == ["MPC_THR_HOVER"]
