"""``fly`` through ``quadtune sitl sih_circle``: the law against stock PX4, prediction on and off.

Each row is a fresh stand-in (``--speed 2``, free ports) and one ``quadtune fly --takeoff 0.85
--duration D`` (D in the adapter's seconds). From the stand-in's own ULog, over the OFFBOARD
segment of the engaged flight from ``--settle`` simulated seconds after it began:

- RMS cross-track: ``analyze --config`` ``rms_xy_m`` (exact distance to the circle);
- speed reached: the mean of the tangential speed ``tau_hat . v_xy`` at the nearest curve point.

The named baseline is ``--baseline px4-position`` at the same speed (PX4's own position
controller on position + velocity setpoints); the law's rows print their ratio to it.

    python benchmarks/bench_fly_sitl.py [--duration 12] [--settle 10]
"""

from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "sih_circle.yaml"
SPEED = 2.0


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "quadtune.cli", *args]


def flight(tmp: Path, v_ref: float, roll_p: float, fly_args: list[str], duration: float) -> Path:
    """One stand-in and one fly; the stand-in's ULog."""
    port, gcs = _free_port(), _free_port()
    p = f"sitl.px4.MC_ROLL_P={roll_p}"
    q = f"sitl.px4.MC_PITCH_P={roll_p}"
    out = tmp / f"run-{time.monotonic_ns()}"
    sitl = subprocess.Popen(
        _cli("sitl", str(CONFIG), "--out", str(out), "--speed", str(SPEED), "--json",
             "--set", p, "--set", q, "--offboard-local", "127.0.0.1:0", "--gcs-local",
             "127.0.0.1:0", "--offboard-remote", f"127.0.0.1:{port}", "--gcs-remote",
             f"127.0.0.1:{gcs}"),
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    try:
        fly = subprocess.run(
            _cli("fly", str(CONFIG), "--connect", f"udpin:127.0.0.1:{port}", "--takeoff", "0.85",
                 "--duration", str(duration), "--ulog", str(out / "fly.ulg"), "--json",
                 "--set", f"movement.v_ref_m_s={v_ref}", *fly_args),
            cwd=ROOT, capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        doc = json.loads(fly.stdout)
        if doc["stop_reason"] != "duration":
            print(
                f"    fly stopped after {doc['engaged_s']:.1f} s engaged: "
                f"{doc['stop_reason']} ({doc['stop_detail']})"
            )
    finally:
        sitl.send_signal(2)
        sitl_out, _ = sitl.communicate(timeout=60)
    return Path(json.loads(sitl_out)["ulog"])


def measure(ulog: Path, v_ref: float, settle_s: float) -> tuple[float, float] | None:
    """(RMS cross-track m, mean tangential speed m/s) over the engaged flight's steady part."""
    from pyulog import ULog

    from quadtune.config import load_config
    from quadtune.core.trajectory import build_curve

    base = _cli("analyze", str(ulog), "--config", str(CONFIG), "--json",
                "--set", f"movement.v_ref_m_s={v_ref}")  # fmt: skip
    doc = json.loads(subprocess.run(base, capture_output=True, text=True, check=True).stdout)
    segs = [s for s in doc["segments"] if s["mode"] == "OFFBOARD"]
    if len(segs) < 2 or segs[1]["t1_s"] - segs[1]["t0_s"] < settle_s + 2.0:
        return None
    t0, t1 = segs[1]["t0_s"] + settle_s, segs[1]["t1_s"] - 0.05
    doc = json.loads(
        subprocess.run([*base, "--window", f"{t0:.3f}:{t1:.3f}"], capture_output=True,
                       text=True, check=True).stdout
    )  # fmt: skip
    s = load_config(CONFIG)
    curve = build_curve(s.trajectory)
    u = ULog(str(ulog), ["vehicle_local_position"])
    d = u.get_dataset("vehicle_local_position").data
    t = (d["timestamp"].astype(np.int64) - u.start_timestamp) / 1e6
    sel = (t >= t0) & (t <= t1)
    pos = np.column_stack([d["x"][sel], d["y"][sel]])
    vel = np.column_stack([d["vx"][sel], d["vy"][sel]])
    tan = curve.tangent(curve.project(pos), curve.sigma(s.movement.direction))
    return float(doc["rms_xy_m"]), float(np.mean(np.sum(tan * vel, axis=1)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=12.0)
    ap.add_argument("--settle", type=float, default=10.0)
    args = ap.parse_args()
    rows = [
        ("0.3 m/s baseline px4-position", 0.3, 6.5, ["--baseline", "px4-position"]),
        ("0.3 m/s law, prediction 1/P", 0.3, 6.5, []),
        ("1.5 m/s baseline px4-position", 1.5, 6.5, ["--baseline", "px4-position"]),
        ("1.5 m/s law, prediction 1/P", 1.5, 6.5, []),
        ("1.5 m/s law, no prediction", 1.5, 6.5, ["--set", "offboard.lag_s=0"]),
        ("1.5 m/s law, MC_ROLL_P 4, 1/P", 1.5, 4.0, []),
        ("1.5 m/s law, MC_ROLL_P 4, none", 1.5, 4.0, ["--set", "offboard.lag_s=0"]),
    ]
    baseline: dict[float, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, v_ref, roll_p, extra in rows:
            res = measure(flight(Path(tmp), v_ref, roll_p, extra, args.duration), v_ref,
                          args.settle)  # fmt: skip
            if res is None:
                print(f"{name:34s} no steady flight (stopped early)")
                continue
            rms, speed = res
            if "baseline" in name:
                baseline[v_ref] = rms
            ratio = (
                f"  x{rms / baseline[v_ref]:.3f} baseline"
                if v_ref in baseline and "baseline" not in name
                else ""
            )  # noqa: E501
            print(f"{name:34s} RMS cross-track {rms * 1e3:7.1f} mm  speed {speed:.3f} m/s "
                  f"({speed / v_ref:6.1%} of v_ref){ratio}")  # fmt: skip


if __name__ == "__main__":
    main()
