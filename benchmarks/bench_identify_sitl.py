"""Does ``quadtune sitl`` with the identified model respond like the real PX4 it came from?

The same commanded attitude sinusoids as ``px4_flights.py excite`` (5 deg roll and pitch at
0.5, 1 and 2 Hz, SET_ATTITUDE_TARGET in OFFBOARD) are flown against the stand-in twice: with
``configs/sih_circle.yaml`` as it is (``sitl.px4.MC_ROLL_P`` 6.5) and with that config after
``quadtune identify PX4_LOG --write`` (the log's own MC_ROLL_P 4.0, drag, motor lag). Each
sinusoid's lag (a sine fit to setpoint and response, as for PX4) is compared with the lag the
same sinusoid had on the real PX4 (``--px4-log``, an ``excite`` flight with its sidecar).

    python benchmarks/bench_identify_sitl.py --px4-log /work/px4-flights/sih_excite.ulg
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import types
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import px4_flights as F  # noqa: E402

CONFIG = ROOT / "configs" / "sih_circle.yaml"
FREQS_HZ = (0.5, 1.0, 2.0)


def _port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _fly_sines(url: str) -> list[dict[str, Any]]:
    link = F.Link(types.SimpleNamespace(offboard_url=url, system_id=1))  # type: ignore[arg-type]
    link.open()
    f = F.Flight(link)
    f.arm_and_offboard()
    f.takeoff()
    f.hold("hold_hover", f.hold_pos, 3.0)
    amp = math.radians(5.0)
    for axis in ("roll", "pitch"):
        for hz in FREQS_HZ:

            def shape(t: float, ax: str = axis, w: float = 2 * math.pi * hz) -> F.Rpy:
                return F._on_axis(ax, amp * math.sin(w * t))

            dur = max(3, round(hz * 3)) / hz
            F.attitude_window(f, f"sine_{axis}_{hz:g}hz", dur, shape, axis=axis, freq_hz=hz)
    return f.windows


def fly_standin(config: Path, out: Path) -> tuple[Path, list[dict[str, Any]]]:
    """The sinusoids against ``quadtune sitl config``; its ULog and the windows in log time."""
    off, gcs = _port(), _port()
    cmd = [sys.executable, "-m", "quadtune.cli", "sitl", str(config), "--out", str(out)]
    cmd += ["--offboard-remote", f"127.0.0.1:{off}", "--offboard-local", "127.0.0.1:0"]
    cmd += ["--gcs-remote", f"127.0.0.1:{gcs}", "--gcs-local", "127.0.0.1:0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        windows = _fly_sines(f"udpin:127.0.0.1:{off}")
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
    log = sorted(out.glob("*.ulg"))[-1]
    return log, F.sidecar(windows, F.ulog_start_s(log))


def sine_lags(log: Path, windows: list[dict[str, Any]]) -> dict[str, float]:
    """Each roll/pitch sinusoid's lag [s] in ``log``, by window name."""
    from quadtune.core.frames import euler_from_quat
    from quadtune.estimate.lag import sine_time_lag_s
    from quadtune.ulog.reader import load_flight

    fl = load_flight(log)
    assert fl.q_sp is not None and fl.q_att is not None
    out = {}
    for w in windows:
        if not w["name"].startswith("sine_") or w.get("axis") not in ("roll", "pitch"):
            continue
        j, f = ("roll", "pitch").index(w["axis"]), w["freq_hz"]
        t = np.arange(w["t0_s"] + 1.0 / f, w["t1_s"], 0.005)
        sp = euler_from_quat(fl.q_sp.values[np.searchsorted(fl.q_sp.t_s, t, "right") - 1])
        q = np.column_stack([np.interp(t, fl.q_att.t_s, fl.q_att.values[:, k]) for k in range(4)])
        att = euler_from_quat(q / np.linalg.norm(q, axis=1, keepdims=True))
        out[w["name"]] = sine_time_lag_s(t, sp[:, j], att[:, j], f)[0]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--px4-log", type=Path, required=True, help="a px4_flights.py excite log")
    args = ap.parse_args()
    from quadtune.commands.identify import identify_log, store_model

    work = Path(tempfile.mkdtemp(prefix="bench-identify-sitl-"))
    identified = work / "identified.yaml"
    shutil.copyfile(CONFIG, identified)
    store_model(identify_log(args.px4_log, identified), identified)
    meta = json.loads(args.px4_log.with_suffix(".json").read_text())
    px4 = sine_lags(args.px4_log, meta["windows"])
    rows = {"stock": fly_standin(CONFIG, work / "stock"),
            "identified": fly_standin(identified, work / "identified")}  # fmt: skip
    lags = {name: sine_lags(log, win) for name, (log, win) in rows.items()}
    for key in sorted(px4):
        cells = [f"{key:18s} PX4 {px4[key]:.3f} s"]
        for name, got in lags.items():
            v = got.get(key, math.nan)
            cells.append(f"{name} {v:.3f} s ({100 * (v / px4[key] - 1):+.0f} %)")
        print(" | ".join(cells))
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
