"""The same ``quadtune fly`` flight through the stand-in and through real PX4 SITL (SIH).

Both run side by side in real time with their default setups (run-sih's EKF2: HOLD refused in
flight; the stand-in's SIH-like estimate error): ``fly sih_circle --takeoff 0.85 --duration 25
--land``. Where they differ, the stand-in is wrong. Compared:

- the sequence of modes fly saw (``vehicle_status.nav_state`` in fly's own ULog, repeats
  removed) and fly's hand-over requests with PX4's answers: equal;
- the steady cross-track RMS by the estimate (fly's ``tracking.steady.rms_xy_m``): within a
  factor 1.5 either way, and both reach 90 % of v_ref.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import pytest
from helpers.fly_process import ROOT, FlyProcess
from helpers.peers import free_udp_port
from helpers.timing import scaled_s

pytestmark = [pytest.mark.px4, pytest.mark.slow]
FACTOR = 1.5
ARGS = ("--takeoff", "0.85", "--duration", "25", "--land")


def _modes(ulog: Path) -> list[int]:
    from pyulog import ULog

    nav = ULog(str(ulog), ["vehicle_status"]).get_dataset("vehicle_status").data["nav_state"]
    out: list[int] = []
    for n in nav.astype(int):
        if not out or out[-1] != n:
            out.append(int(n))
    return out


def _fly(url: str, ulog: Path, out: dict[str, Any], key: str) -> None:
    fly = FlyProcess("sih_circle", url, ulog, *ARGS)
    out[key] = (*fly.result(scaled_s(300.0)), fly.stderr())


def test_fly_flies_the_same_on_the_stand_in_and_on_px4(px4_sitl, tmp_path):
    px4 = px4_sitl()
    port = free_udp_port()
    sitl = subprocess.Popen(
        [
            sys.executable, "-m", "quadtune.cli", "sitl", "sih_circle", "--out", str(tmp_path),
            "--offboard-local", "127.0.0.1:0", "--gcs-local", "127.0.0.1:0",
            "--offboard-port", str(port), "--gcs-port", "9", "--truth-port", "9",
        ],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )  # fmt: skip
    out: dict[str, Any] = {}
    runs = [
        threading.Thread(target=_fly, args=(px4.offboard_url, tmp_path / "px4.ulg", out, "px4")),
        threading.Thread(
            target=_fly, args=(f"udpin:127.0.0.1:{port}", tmp_path / "sitl.ulg", out, "sitl")
        ),
    ]
    try:
        for t in runs:
            t.start()
        for t in runs:
            t.join()
    finally:
        sitl.send_signal(signal.SIGINT)
        sitl.communicate(timeout=scaled_s(60.0))
    (code_p, px, err_p), (code_s, st, err_s) = out["px4"], out["sitl"]
    assert code_p == 0, err_p
    assert code_s == 0, err_s
    assert _modes(tmp_path / "sitl.ulg") == _modes(tmp_path / "px4.ulg")
    hand = [[(r["mode"], r["granted"]) for r in d["on_stop"]["requests"]] for d in (st, px)]
    assert hand[0] == hand[1] == [("AUTO_LOITER", False), ("AUTO_LAND", True)], hand
    rms_p, rms_s = px["tracking"]["steady"]["rms_xy_m"], st["tracking"]["steady"]["rms_xy_m"]
    print(f"steady RMS cross-track by the estimate: PX4 {rms_p:.3f} m, stand-in {rms_s:.3f} m")
    assert 1 / FACTOR <= rms_s / rms_p <= FACTOR, (rms_s, rms_p)
    for d in (px, st):
        assert d["tracking"]["steady"]["speed_frac_of_v_ref"] > 0.9, d["tracking"]
