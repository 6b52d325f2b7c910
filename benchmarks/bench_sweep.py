"""Benchmark ``quadtune sweep``: 1,000 ``bench_circle`` runs from the command's start to the file.

Run: ``python benchmarks/bench_sweep.py [--runs N] [--baseline-runs K] [--workers W] [--json]``.

Timed, each in a fresh process, in this order on this machine (after one untimed
``simulate`` process that fills numba's kernel cache, so neither side pays a compilation):

- **baseline**: a shell loop of ``quadtune simulate configs/bench_circle.yaml --no-plots --json
  --set gains.k_f=...`` processes, K of them one after another (what a user writes today), the
  mean per run extrapolated to N runs;
- **sweep**: ``quadtune sweep configs/bench_circle.yaml --grid ... --out DIR --no-plots --json``
  over N runs (a 3-axis grid of gains.k_f, gains.k_z and movement.v_ref_m_s), from the process
  start to ``DIR/results.parquet`` on disk, on the local cluster (W worker processes, default:
  the cores).

Printed: both times, the ratio baseline / sweep, runs per second, and the sweep's own split
(cluster start and table vs flight time, from its summary ``wall_s`` and the table's
``wall_s`` column). Target: N = 1,000 runs in <= 30 s.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "bench_circle.yaml"
QUADTUNE = [sys.executable, "-m", "quadtune.cli"]
TARGET_S = 30.0


def _grid(n_runs: int) -> list[str]:
    """Three grid axes whose product is at least n_runs (runs beyond n_runs are not cut)."""
    side = max(1, round(n_runs ** (1.0 / 3.0)))
    third = max(1, math.ceil(n_runs / (side * side)))
    return [
        "--grid",
        f"gains.k_f=1.5:2.5:{side}",
        "--grid",
        f"gains.k_z=1.0:1.6:{side}",
        "--grid",
        f"movement.v_ref_m_s=0.2:0.4:{third}",
    ]


def baseline(k: int) -> float:
    """Mean wall time (s) of one ``quadtune simulate`` process, over k processes in a row.

    One untimed process first: it fills numba's on-disk cache if the sources changed, so
    neither side pays the one-time compilation.
    """
    with tempfile.TemporaryDirectory() as tmp:
        warm = [*QUADTUNE, "simulate", str(CONFIG), "--no-plots", "--json", "--out", tmp]
        subprocess.run(warm, check=True, capture_output=True)
        t0 = time.perf_counter()
        for i in range(k):
            k_f = 1.5 + i / max(1, k - 1)
            cmd = [*QUADTUNE, "simulate", str(CONFIG), "--no-plots", "--json", "--out", tmp]
            subprocess.run([*cmd, "--set", f"gains.k_f={k_f}"], check=True, capture_output=True)
        return (time.perf_counter() - t0) / k


def run_sweep(n_runs: int, workers: int | None) -> dict[str, Any]:
    """Wall time of one ``quadtune sweep`` process over the grid, and what it reported."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [*QUADTUNE, "sweep", str(CONFIG), *_grid(n_runs), "--out", tmp, "--no-plots"]
        cmd += ["--json"] + (["--workers", str(workers)] if workers else [])
        t0 = time.perf_counter()
        out = subprocess.run(cmd, check=True, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        assert (Path(tmp) / "results.parquet").stat().st_size > 0
        import pandas as pd

        table = pd.read_parquet(Path(tmp) / "results.parquet")
    summary = json.loads(out.stdout)
    return {
        "runs": summary["runs"],
        "wall_s": wall,
        "inside_s": summary["wall_s"],
        "flight_cpu_s": float(table["wall_s"].sum()),
        "mean_run_s": float(table["wall_s"].mean()),
        "diverged": summary["diverged"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000, help="runs in the sweep (default 1000)")
    ap.add_argument("--baseline-runs", type=int, default=5, help="simulate processes timed")
    ap.add_argument("--workers", type=int, default=None, help="local worker processes")
    ap.add_argument("--json", action="store_true", help="print the numbers as JSON")
    args = ap.parse_args()
    per_run = baseline(args.baseline_runs)
    sweep = run_sweep(args.runs, args.workers)
    n = sweep["runs"]
    res = {
        "baseline_per_run_s": per_run,
        "baseline_extrapolated_s": per_run * n,
        **{f"sweep_{k}": v for k, v in sweep.items()},
        "ratio": per_run * n / sweep["wall_s"],
        "runs_per_s": n / sweep["wall_s"],
        "target_met": n >= 1000 and sweep["wall_s"] <= TARGET_S * n / 1000,
    }
    if args.json:
        print(json.dumps(res, indent=2))
        return
    print(f"baseline: {args.baseline_runs} `quadtune simulate` processes, {per_run:.3f} s each")
    print(f"  extrapolated to {n} runs: {per_run * n:.1f} s")
    print(f"sweep: {n} runs in {sweep['wall_s']:.1f} s ({res['runs_per_s']:.1f} runs/s)")
    print(f"  inside the command: {sweep['inside_s']:.1f} s")
    print(
        f"  flights: {sweep['flight_cpu_s']:.1f} worker-s, {sweep['mean_run_s'] * 1e3:.0f} ms each"
    )
    print(f"  diverged: {sweep['diverged']}")
    print(f"ratio baseline / sweep: {res['ratio']:.1f}x")
    target = TARGET_S * n / 1000
    verdict = "met" if res["target_met"] else "NOT met"
    print(f"target {target:.0f} s for {n} runs: {verdict}")


if __name__ == "__main__":
    main()
