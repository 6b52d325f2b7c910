"""Benchmark ``quadtune design`` (not a test): ``python benchmarks/bench_design.py``.

On the thesis vehicle and 0.4 m circle (configs/thesis_circle.yaml, 30 s, rigid body, 30 ms
motor lag, mocap-like sensors), the steady RMS cross-track (metrics.json ``rms_xy_m``) at
0.3, 1.0 and 1.5 m/s and at the design envelope's maximum, for:

- ``thesis``: the thesis's gains with the shipped options (ref_derivatives: filtered), the
  baseline every ratio is printed against;
- ``thesis+analytic``: the same gains with ``ref_derivatives: analytic`` (and zero, for the
  three-mode comparison);
- ``design``: what ``quadtune design --speed V`` writes (gains, analytic derivatives, the
  position-delay prediction);
- ``se3``: the SE(3) baseline with its default gains.

Also the seconds with the tilt limit active and with a motor saturated over the whole run,
and the design command's own wall time. ``--json`` prints the rows as JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from quadtune.commands.design import DesignOptions, design_settings, run_design
from quadtune.config import load_config
from quadtune.sim.metrics import compute_metrics
from quadtune.sim.simulate import simulate

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "configs" / "thesis_circle.yaml"


def fly(overrides: list[str]) -> dict[str, object]:
    s = load_config(CONFIG, overrides)
    m = compute_metrics(simulate(s), s.controller.type)
    sat = m["saturation"]
    return {
        "rms_xy_m": m["rms_xy_m"],
        "tilt_limit_s": sat["tilt"]["time_s"],
        "motors_saturated_s": sat["motors"]["time_s"],
        "diverged": m["diverged"],
    }


def settings_for(speed: float) -> tuple[list[str], dict[str, object]]:
    t0 = time.perf_counter()
    r = run_design(CONFIG, (), DesignOptions(speed_m_s=speed))
    wall = time.perf_counter() - t0
    sets = design_settings(r.gains, r.position_delay_s, speed)
    over = [f"{k}={v}" for k, v in sets.items()]
    info = {"feasible": r.feasible, "max_speed_m_s": r.max_speed_m_s, "design_wall_s": wall}
    return over, info


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    envelope = run_design(CONFIG, (), DesignOptions()).max_speed_m_s
    rows = []
    for v in (0.3, 1.0, 1.5, math.floor(envelope * 1000) / 1000):
        speed = [f"movement.v_ref_m_s={v}"]
        design_over, info = settings_for(v)
        row = {"v_ref_m_s": v, **info}
        row["thesis"] = fly(speed)
        row["thesis+zero"] = fly([*speed, "controller.ref_derivatives=zero"])
        row["thesis+analytic"] = fly([*speed, "controller.ref_derivatives=analytic"])
        row["design"] = fly(design_over)
        row["se3"] = fly([*speed, "controller.type=se3"])
        rows.append(row)
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    names = ("thesis", "thesis+zero", "thesis+analytic", "design", "se3")
    print(f"envelope maximum (design, tilt margin 0.85): {envelope:.3f} m/s")
    print("v_ref m/s | " + " | ".join(f"{n} RMS m (x thesis)" for n in names))
    for row in rows:
        base = row["thesis"]["rms_xy_m"]
        cells = []
        for n in names:
            r = row[n]
            tag = " DIVERGED" if r["diverged"] else ""
            cells.append(
                f"{r['rms_xy_m']:.4f} ({r['rms_xy_m'] / base:.3g}x; tilt {r['tilt_limit_s']:.1f} s,"
                f" motors {r['motors_saturated_s']:.1f} s){tag}"
            )
        print(f"{row['v_ref_m_s']:g} | " + " | ".join(cells))
        print(f"    design wall time {row['design_wall_s']:.2f} s, feasible {row['feasible']}")


if __name__ == "__main__":
    main()
