"""Benchmark the ``quadtune sitl`` PX4 stand-in: its attitude-loop lag and the stock-PX4 circle.

Run: ``python benchmarks/bench_sitl.py [--speed X] [--seconds S]``.

1. **Attitude-loop lag** (in-process): a 5 deg roll sinusoid through OFFBOARD attitude
   setpoints; the lag is the fitted phase delay over omega, at the thesis circle's turn rates
   (0.3 and 1.5 m/s on 0.4 m: 0.75 and 3.75 rad/s), for MC_ROLL_P = 4 and the default 6.5.
   Baseline: 0.23-0.26 s measured on PX4's SIH at MC_ROLL_P = 4 by the off-board prototype.
2. **Stock PX4 on the circle** (over UDP): the sitl in a subprocess; a pymavlink client arms,
   takes off, and streams SET_POSITION_TARGET_LOCAL_NED (a point moving along the circle at
   v_ref, with its velocity as feed-forward) at 50 Hz in OFFBOARD; ``quadtune analyze --config``
   gives the cross-track RMS over the second half of the run; "reached" is the mean horizontal
   speed there. Baseline: the prototype's stock PX4
   on SIH (0.3 m/s: reached 0.34, RMS 0.133 m; 1.5 m/s: reached 0.73, RMS 0.162 m).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "tests"))

import numpy as np  # noqa: E402
from helpers.sitl_client import SitlProcess, Streamer  # noqa: E402

from quadtune.config import load_config  # noqa: E402

PROTOTYPE = {0.3: (0.34, 0.133), 1.5: (0.73, 0.162)}  # reached m/s, radial RMS m on real SIH


def attitude_lags() -> None:
    sys.path.insert(0, str(ROOT / "tests" / "unit"))
    from test_px4_model import roll_lag_s

    print("attitude-loop lag (s), baseline 0.23-0.26 s on SIH at MC_ROLL_P = 4")
    for p in (4.0, 6.5):
        lags = [roll_lag_s(p, w, cycles=4) for w in (0.75, 3.75)]
        print(f"  MC_ROLL_P {p:>4}: {lags[0]:.3f} at 0.75 rad/s, {lags[1]:.3f} at 3.75 rad/s")


def circle(v_ref: float, speed: float, seconds: float, tmp: Path) -> dict:
    """Fly the stock circle at ``v_ref``; analyze's document of the steady part."""
    s = load_config(ROOT / "configs" / "sih_circle.yaml")
    cx, cy = s.trajectory.center_m
    r, z = s.trajectory.radius_m, -s.movement.z_ref_m
    sign = 1.0 if s.movement.direction == "cw" else -1.0  # x north, y east: cw = +theta
    p = SitlProcess(tmp, "--speed", f"{speed:g}")
    off = p.offboard
    try:
        off.wait(lambda c: "HEARTBEAT" in c.latest, 20.0, "a heartbeat")
        assert off.command(400, 1) == 0
        assert off.command(22, 0, 0, 0, math.nan, 0, 0, -z) == 0
        off.wait(lambda c: c.mode() == (4, 3), 30.0, "HOLD after takeoff")
        t0 = time.monotonic()
        w = sign * v_ref / r

        def send() -> None:
            th = math.pi + w * (time.monotonic() - t0) * speed  # start at the west point
            x, y = cx + r * math.cos(th), cy + r * math.sin(th)
            vx, vy = -r * w * math.sin(th), r * w * math.cos(th)
            off.conn.mav.set_position_target_local_ned_send(
                0, 1, 1, 1, 64 | 128 | 256 | 1024 | 2048, x, y, z, vx, vy, 0, 0, 0, 0, 0, 0
            )

        stream = Streamer(send, 0.02 / speed)
        time.sleep(1.5 / speed)
        assert off.set_mode(6) == 0
        t_engaged = off.latest["LOCAL_POSITION_NED"].time_boot_ms / 1e3
        time.sleep(seconds / speed)
        stream.stop()
    finally:
        code, doc = p.stop()
    from typer.testing import CliRunner

    from quadtune.cli import app

    window = f"{t_engaged + seconds / 2:.1f}:{t_engaged + seconds:.1f}"  # the second half
    args = ["analyze", doc["ulog"], "--json", "--config", str(ROOT / "configs" / "sih_circle.yaml"),
            "--set", f"movement.v_ref_m_s={v_ref}", "--window", window]  # fmt: skip
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    from quadtune.ulog.reader import load_flight

    vel = load_flight(doc["ulog"]).vel_ned_m_s
    t0, t1 = (float(x) for x in window.split(":"))
    keep = (vel.t_s >= t0) & (vel.t_s <= t1)
    out["reached_m_s"] = float(np.mean(np.hypot(vel.values[keep, 0], vel.values[keep, 1])))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=4.0, help="sitl --speed")
    ap.add_argument("--seconds", type=float, default=40.0, help="simulated seconds per circle run")
    args = ap.parse_args()
    attitude_lags()
    print("stock PX4 (position setpoints) on the 0.4 m circle through the sitl")
    with tempfile.TemporaryDirectory() as tmp:
        for v in (0.3, 1.5):
            d = circle(v, args.speed, args.seconds, Path(tmp))
            reached, rms = PROTOTYPE[v]
            print(f"  v_ref {v}: reached {d['reached_m_s']:.2f} m/s (SIH {reached}), steady "
                  f"cross-track RMS {d['rms_xy_m']:.3f} m (SIH {rms:.3f})")  # fmt: skip


if __name__ == "__main__":
    main()
