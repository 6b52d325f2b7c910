"""The thesis's regime on real PX4: the law against stock PX4 with emulated motion capture.

As ``bench_fly_px4.py``, but EKF2 fuses SIH's ground truth with 1 mm of noise as external vision
(``mocap_bridge.py``) instead of GPS, baro and range finder, so the estimate is close to the
truth and the controllers, not the estimator, set the error. Target: truth RMS <= 2 cm at
0.3 m/s for the law.

Usage: python benchmarks/bench_fly_mocap.py [--duration 40] [--speed 0.3] [--set key=value ...]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_fly_px4 import fly_once  # noqa: E402
from mocap_bridge import VISION_EKF2  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=40.0)
    ap.add_argument("--speed", type=float, default=0.3)
    ap.add_argument("--noise", type=float, default=0.001, help="mocap position noise, m")
    ap.add_argument("--set", action="append", default=[], help="config override for the law")
    a = ap.parse_args()
    speed = ["--set", f"movement.v_ref_m_s={a.speed}"]
    # a vision-fed EKF2's velocity follows its position above 0.3 Hz too: blend up to 1.6 Hz
    law_sets = ["--set", "offboard.velocity_blend_s=0.1"]
    law_sets += [x for kv in a.set for x in ("--set", kv)]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        kw = {"px4_params": VISION_EKF2, "mocap_noise_m": a.noise}
        law = fly_once(work, "law", a.duration, speed + law_sets, **kw)  # type: ignore[arg-type]
        base = fly_once(work, "stock", a.duration, [*speed, "--baseline", "px4-position"], **kw)  # type: ignore[arg-type]
    for name, r in (("law", law), ("stock px4", base)):
        print(
            f"{name:10s} mocap, v_ref {a.speed:.2f} m/s: truth RMS {r['truth_rms_m']:.4f} m, "
            f"estimate RMS {r['est_rms_m']:.4f} m, speed {100 * r['speed_frac']:.0f} % of v_ref, "
            f"exit {r['exit_code']}"
        )
    print(f"law / stock (truth): {law['truth_rms_m'] / base['truth_rms_m']:.2f}")


if __name__ == "__main__":
    main()
