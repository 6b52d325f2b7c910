"""Benchmark ``run_batch``: 1,000 ``bench_circle`` flights from a cold process to a results file.

Run: ``python benchmarks/bench_batch.py [--runs N] [--threads N] [--baseline-runs K] [--json]``.

The timed span is a fresh ``python`` process doing what a sweep does: import quadtune, load
``configs/bench_circle.yaml``, draw N scenarios (seeded Monte Carlo: mass +-20 %, a CoM offset up
to 1 cm in x and y, k_f and alpha_f +-30 %, each with its own seed), fly them all through
``quadtune.sim.batch.run_batch`` (compiled loop, worker threads) and write one row per run
(parameters and every ``metrics.json`` key) to ``results.csv`` with pandas. Its wall time, from
the process's start to the file, is the number the target names: <= 30 s for 1,000 runs on this
2-core machine. The child also reports where its time went (imports and JIT cache load, the
batch, the file), the CPU seconds the batch used (over all its threads) and the load average, since
other work on a shared machine stretches the wall time.

Baselines, measured in the same run on the same machine:

- ``python loop``: K of the same runs flown in-process by the Python loop
  (``reference_loop.simulate_reference`` plus the same metrics), scaled to N;
- ``simulate process``: one ``quadtune simulate bench_circle --no-plots`` process (a shell loop
  of such processes was the way to sweep before ``run_batch``), scaled to N.

Wall times move with the machine's load; the ratios are measured side by side.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "bench_circle.yaml"
TARGET_S = 30.0
TARGET_RUNS = 1000

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import dataclasses
import numpy as np
import pandas as pd
from quadtune.config import load_config
from quadtune.sim.batch import run_batch
t_import = time.perf_counter() - t0
n, threads, config, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4]
base = load_config(config)
rng = np.random.default_rng(2026)
rows, scenarios = [], []
for i in range(n):
    mass = base.vehicle.mass_kg * rng.uniform(0.8, 1.2)
    com = (rng.uniform(-0.01, 0.01), rng.uniform(-0.01, 0.01), 0.0)
    k_f = base.gains.k_f * rng.uniform(0.7, 1.3)
    alpha_f = base.gains.alpha_f * rng.uniform(0.7, 1.3)
    s = dataclasses.replace(
        base,
        vehicle=dataclasses.replace(base.vehicle, mass_kg=mass),
        disturbances=dataclasses.replace(base.disturbances, com_offset_frd_m=com),
        gains=dataclasses.replace(base.gains, k_f=k_f, alpha_f=alpha_f),
        simulation=dataclasses.replace(base.simulation, seed=i),
    )
    scenarios.append(s)
    rows.append({"vehicle.mass_kg": mass, "disturbances.com_offset_frd_m": list(com),
                 "gains.k_f": k_f, "gains.alpha_f": alpha_f, "simulation.seed": i})
t1, c1 = time.perf_counter(), time.process_time()
runs = run_batch(scenarios, threads=threads or None)
t_batch, cpu_batch = time.perf_counter() - t1, time.process_time() - c1
t2 = time.perf_counter()
metrics = pd.json_normalize([b.metrics for b in runs])
table = pd.concat([pd.DataFrame(rows), metrics], axis=1).assign(wall_s=[b.wall_s for b in runs])
table.to_csv(out, index=False)
t_write = time.perf_counter() - t2
print(json.dumps({"import_s": t_import, "batch_s": t_batch, "batch_cpu_s": cpu_batch,
                  "write_s": t_write, "load_avg": __import__("os").getloadavg()[0],
                  "diverged": sum(b.diverged is not None for b in runs),
                  "sim_wall_mean_s": float(np.mean([b.metrics["sim_wall_s"] for b in runs])),
                  "run_wall_mean_s": float(np.mean([b.wall_s for b in runs])),
                  "rows": len(table)}))
"""


def timed_batch(n: int, threads: int) -> dict[str, Any]:
    """The cold-process batch: wall time from process start to the results file."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "results.csv"
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-c", CHILD, str(n), str(threads), str(CONFIG), str(out)],
            capture_output=True,
            text=True,
            check=False,
        )
        wall = time.perf_counter() - t0
        if proc.returncode != 0 or not out.is_file():
            raise SystemExit(f"batch child failed ({proc.returncode}): {proc.stderr.strip()}")
        return dict(json.loads(proc.stdout.strip().splitlines()[-1]), wall_s=wall)


def python_loop_s(k: int) -> float:
    """Mean time (s) of one run through the Python loop plus its metrics, over k runs."""
    import dataclasses

    from quadtune.config import load_config
    from quadtune.sim.metrics import compute_metrics
    from quadtune.sim.reference_loop import simulate_reference

    base = load_config(CONFIG)
    simulate_reference(base)  # warm-up (kernels of the plant, the curve's imports)
    t0 = time.perf_counter()
    for i in range(k):
        s = dataclasses.replace(base, simulation=dataclasses.replace(base.simulation, seed=i))
        compute_metrics(simulate_reference(s), s.controller.type)
    return (time.perf_counter() - t0) / k


def simulate_process_s() -> float:
    """Wall time (s) of one ``quadtune simulate bench_circle --no-plots`` process."""
    exe = shutil.which("quadtune")
    cmd = [exe] if exe else [sys.executable, "-m", "quadtune.cli"]
    with tempfile.TemporaryDirectory() as tmp:
        args = [*cmd, "simulate", str(CONFIG), "--out", tmp, "--no-plots"]
        t0 = time.perf_counter()
        proc = subprocess.run(args, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed ({proc.returncode}): {proc.stderr.strip()}")
    return wall


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=TARGET_RUNS, help="flights in the batch")
    ap.add_argument("--threads", type=int, default=0, help="worker threads (0: one per core)")
    ap.add_argument("--baseline-runs", type=int, default=5, help="Python-loop runs timed")
    ap.add_argument("--json", action="store_true", help="print the numbers as JSON at the end")
    args = ap.parse_args(argv)

    timed_batch(2, args.threads)  # fills numba's on-disk cache, as any earlier run would have
    batch = timed_batch(args.runs, args.threads)
    per_run_py = python_loop_s(args.baseline_runs)
    per_process = simulate_process_s()
    n = args.runs
    report = {
        "runs": n,
        "batch": batch,
        "python_loop_per_run_s": per_run_py,
        "simulate_process_s": per_process,
        "ratios": {
            "python loop": per_run_py * n / batch["wall_s"],
            "simulate process": per_process * n / batch["wall_s"],
        },
    }
    print(f"{n} bench_circle flights (Monte Carlo: mass, CoM, k_f, alpha_f, seed), cold process:")
    print(
        f"  start to results.csv: {batch['wall_s']:.2f} s (imports and JIT cache "
        f"{batch['import_s']:.2f} s, run_batch {batch['batch_s']:.2f} s, "
        f"CSV {batch['write_s']:.2f} s); {batch['diverged']} diverged"
    )
    print(
        f"  run_batch used {batch['batch_cpu_s']:.1f} CPU s (all threads; the load average was "
        f"{batch['load_avg']:.1f} on {os.cpu_count()} cores: the machine was shared)"
    )
    print(
        f"  per run: compiled flight {batch['sim_wall_mean_s'] * 1e3:.1f} ms, flight and "
        f"metrics {batch['run_wall_mean_s'] * 1e3:.1f} ms (on its thread)"
    )
    if n == TARGET_RUNS:
        verdict = "met" if batch["wall_s"] <= TARGET_S else "NOT met"
        print(f"  target <= {TARGET_S:g} s for {TARGET_RUNS} runs: {verdict}")
    print("baselines (same machine, same run), scaled to the same number of flights:")
    print(
        f"  Python loop + metrics: {per_run_py:.3f} s/run -> {per_run_py * n:.1f} s: "
        f"run_batch is {report['ratios']['python loop']:.1f}x faster"
    )
    print(
        f"  `quadtune simulate` processes: {per_process:.2f} s each -> {per_process * n:.0f} s: "
        f"run_batch is {report['ratios']['simulate process']:.1f}x faster"
    )
    if args.json:
        print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
