"""Benchmark ``analyze`` over many logs (not a test): ``python benchmarks/bench_analyze_many.py``.

200 logs in a temporary directory: copies of a simulated ``thesis_circle`` flight (30 s,
``quadtune simulate``), each analysed against its config. The baseline is one process: the same
rows built one log after the other in this process, no executor, in the same run. The candidate
is ``analyze_many(jobs=2)``: the project's Dask executor with two single-threaded local worker
processes, timed end to end (cluster start, worker imports included), best of ``--repeat``.
Target on 2 cores: ratio (one process / candidate) >= 1.7. For the choice of executor two
alternatives are timed too (``--no-alternatives`` skips them): a
``concurrent.futures.ProcessPoolExecutor`` of two forked processes (what many-log analyze used
before), and one Dask worker process with two threads (pyulog's parsing holds the GIL). Every
table must equal the baseline's. The load average and the CPU seconds of each run are printed:
on a machine whose cores are busy with other work the ratio cannot reach the core count.

Options: ``--logs 200``, ``--jobs 2``, ``--repeat 2``, ``--no-alternatives``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]


def _cpu_s() -> float:
    """CPU seconds of this process and its finished children (user + system)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _make_logs(d: Path, n: int) -> list[Path]:
    from quadtune.commands.simulate import run_simulation

    result = run_simulation(REPO / "configs" / "thesis_circle.yaml", d / "sim", ())
    src = result.out_dir / "thesis_circle.ulg"
    logs = []
    for k in range(n):
        p = d / "logs" / f"flight_{k:03d}.ulg"
        p.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, p)
        logs.append(p)
    return logs


def _serial(logs: list[Path], opts: Any) -> Any:
    """The baseline: every log in this process, in order, through the same row function."""
    import pandas as pd

    from quadtune.analysis.table import COLUMNS
    from quadtune.commands.analyze import log_rows

    rows = [row for p in logs for row in log_rows(p, opts)]
    table = pd.DataFrame(rows, columns=list(COLUMNS))
    table["is_segment"] = table["is_segment"].astype(bool)
    return table


def _pool(logs: list[Path], opts: Any, jobs: int) -> Any:
    """A ProcessPoolExecutor of ``jobs`` forked processes, one log per task."""
    import functools
    from concurrent.futures import ProcessPoolExecutor

    import pandas as pd

    from quadtune.analysis.table import COLUMNS
    from quadtune.commands.analyze import log_rows

    with ProcessPoolExecutor(max_workers=jobs) as pool:
        per_log = list(pool.map(functools.partial(log_rows, options=opts), logs))
    table = pd.DataFrame([r for rows in per_log for r in rows], columns=list(COLUMNS))
    table["is_segment"] = table["is_segment"].astype(bool)
    return table


def _threads(logs: list[Path], opts: Any, jobs: int) -> Any:
    """One Dask worker process with ``jobs`` threads, through analyze_many's own path."""
    import logging

    from distributed import LocalCluster

    from quadtune.commands.analyze import analyze_many

    with LocalCluster(
        n_workers=1,
        threads_per_worker=jobs,
        processes=True,
        host="127.0.0.1",
        scheduler_port=0,
        dashboard_address="127.0.0.1:0",
        silence_logs=logging.ERROR,
    ) as cluster:
        return analyze_many(logs, opts, scheduler=cluster.scheduler_address).table


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=int, default=200)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--no-alternatives", action="store_true")
    args = ap.parse_args()

    from quadtune.analysis.result import AnalyzeOptions
    from quadtune.commands.analyze import analyze_many

    opts = AnalyzeOptions(config=REPO / "configs" / "thesis_circle.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        logs = _make_logs(Path(tmp), args.logs)
        size_mb = logs[0].stat().st_size / 1e6
        runs: dict[str, Callable[[], Any]] = {
            "one process": lambda: _serial(logs, opts),
            f"dask {args.jobs} worker processes": lambda: (
                analyze_many(logs, opts, jobs=args.jobs).table
            ),
        }
        if not args.no_alternatives:
            runs[f"ProcessPool {args.jobs} forks"] = lambda: _pool(logs, opts, args.jobs)
            runs[f"dask 1 worker, {args.jobs} threads"] = lambda: _threads(logs, opts, args.jobs)
        load0 = os.getloadavg()[0]
        timed = {name: _timed(fn, args.repeat) for name, fn in runs.items()}
        load1 = os.getloadavg()[0]
    print(f"{args.logs} logs of {size_mb:.2f} MB (simulated thesis_circle, 30 s)")
    print(f"load average before / after: {load0:.1f} / {load1:.1f} on {os.cpu_count()} CPUs")
    one, _, base = timed["one process"]
    for name, (wall, cpu, table) in timed.items():
        per = 1000 * wall / args.logs
        same = table.equals(base)
        print(
            f"{name:28s} {wall:7.2f} s  ({per:5.1f} ms/log, CPU {cpu:5.1f} s)  "
            f"ratio {one / wall:5.2f}x  table equal: {same}"
        )
    print("target: dask worker processes >= 1.7x one process on 2 cores")


def _timed(fn: Callable[[], Any], repeat: int) -> tuple[float, float, Any]:
    """Best wall time of ``repeat`` calls, that call's CPU seconds (children too), a result."""
    best, cpu, table = float("inf"), 0.0, None
    for _ in range(repeat):
        c0 = _cpu_s()
        t0 = time.perf_counter()
        table = fn()
        wall = time.perf_counter() - t0
        if wall < best:
            best, cpu = wall, _cpu_s() - c0
    return best, cpu, table


if __name__ == "__main__":
    main()
