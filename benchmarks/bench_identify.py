"""``identify`` against the time pyulog takes to read the same log, and its accuracy on PX4 SIH.

Timing (same process, same run): for each log, the best of ``--repeat`` runs of

- the baseline: ``pyulog.ULog(path)``, every topic read, as Flight Review and most tools do;
- ``quadtune.commands.identify.identify_log(path, config)``: reading the topics it needs,
  every estimate (no plots);

and the ratio identify / pyulog (target <= 2). The logs are the largest shared sample
(``../shared/ulog-samples``, found by size) and the largest PX4 SIH flight given by ``--px4``.

Accuracy (``--px4 DIR`` with the flights of ``benchmarks/px4_flights.py``): for each excite
flight, the identified hover thrust against 0.490, drag against SIH_KDV 1.0, and the attitude
lag against the lag each commanded sinusoid shows in its sidecar window.

    python benchmarks/bench_identify.py [--px4 /work/px4-flights] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "sih_circle.yaml"
SHARED = ROOT.parent / "shared" / "ulog-samples"


def timing(path: Path, repeat: int) -> dict[str, float]:
    """Best of ``repeat`` of each, the two interleaved so that both see the same load."""
    from pyulog import ULog

    from quadtune.commands.identify import identify_log

    identify_log(path, CONFIG)  # imports and caches warm, as for the baseline's first run
    base, ident = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        ULog(str(path))
        t1 = time.perf_counter()
        identify_log(path, CONFIG)
        t2 = time.perf_counter()
        base.append(t1 - t0)
        ident.append(t2 - t1)
    return {"pyulog_s": min(base), "identify_s": min(ident), "ratio": min(ident) / min(base)}


def _sine_lags(path: Path) -> dict[str, list[tuple[float, float]]]:
    """(freq, lag) of each commanded roll/pitch sinusoid, from the sidecar's windows."""
    from quadtune.core.frames import euler_from_quat
    from quadtune.estimate.lag import sine_time_lag_s
    from quadtune.ulog.reader import load_flight

    meta = json.loads(path.with_suffix(".json").read_text())
    log = load_flight(path)
    out: dict[str, list[tuple[float, float]]] = {"roll": [], "pitch": []}
    for w in meta["windows"]:
        axis = w.get("axis")
        if not w["name"].startswith("sine_") or axis not in out:
            continue
        j, f = ("roll", "pitch").index(axis), w["freq_hz"]
        t = np.arange(w["t0_s"] + 1.0 / f, w["t1_s"], 0.005)
        sp = euler_from_quat(log.q_sp.values[np.searchsorted(log.q_sp.t_s, t, "right") - 1])
        q = np.column_stack([np.interp(t, log.q_att.t_s, log.q_att.values[:, k]) for k in range(4)])
        att = euler_from_quat(q / np.linalg.norm(q, axis=1, keepdims=True))
        out[axis].append((f, sine_time_lag_s(t, sp[:, j], att[:, j], f)[0]))
    return out


def accuracy(path: Path) -> None:
    from quadtune.commands.identify import identify_log

    r = identify_log(path, CONFIG)
    h, d = r.hover_thrust.value, r.drag.value
    print(f"{path.name}:")
    if h is not None:
        print(f"  hover thrust {h:.4f} (true 0.490: {100 * (h / 0.490 - 1):+.1f} %)")
    if d is not None:
        print(f"  drag {d:.3f} N s/m (SIH_KDV 1.0: {100 * (d - 1):+.1f} %)")
    for axis, lags in _sine_lags(path).items():
        lag = r.attitude_lag[axis].value
        if lag is None:
            continue
        for f, m in lags:
            print(f"  {axis} lag {lag:.3f} s vs the {f:g} Hz sinusoid's {m:.3f} s:"
                  f" {100 * (lag / m - 1):+.1f} %")  # fmt: skip
    tau = r.motor_time_constant.value
    if tau is not None:
        print(
            f"  motor time constant {tau:.4f} s (SIH_T_TAU 0.05: {100 * (tau / 0.05 - 1):+.1f} %)"
        )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--px4", type=Path, default=None, help="directory of PX4 SIH flights")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    logs = []
    if SHARED.is_dir():
        logs.append(max(SHARED.glob("*.ulg"), key=lambda p: p.stat().st_size))
    px4 = sorted(args.px4.glob("*.ulg"), key=lambda p: p.stat().st_size) if args.px4 else []
    if px4:
        logs.append(px4[-1])
    if not logs:
        raise SystemExit("error: no log: ../shared/ulog-samples is missing and no --px4 DIR")
    for path in logs:
        t = timing(path, args.repeat)
        mb = path.stat().st_size / 1e6
        print(
            f"{path.name} ({mb:.2f} MB): pyulog {t['pyulog_s']:.3f} s, identify"
            f" {t['identify_s']:.3f} s, ratio {t['ratio']:.2f} (target <= 2)"
        )
    for path in px4:
        if path.with_suffix(".json").is_file() and "excite" in path.name:
            accuracy(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
