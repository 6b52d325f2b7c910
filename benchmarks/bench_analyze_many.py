"""Benchmark ``analyze`` over many logs (not a test): ``python benchmarks/bench_analyze_many.py``.

200 logs in a temporary directory: copies of a simulated ``thesis_circle`` flight (30 s,
``quadtune simulate``), each analysed against its config. The baseline is the same table built
in one process (``jobs=1``), in the same run; the candidate uses ``--jobs`` worker processes
(default 2). Both are timed end to end (pool start-up included), best of ``--repeat``. Target on
2 cores: ratio (one process / workers) >= 1.7. The tables must be identical. The load average
and the CPU seconds of each run are printed: on a machine whose cores are busy with other work
the ratio cannot reach the core count.

Options: ``--logs 200``, ``--jobs 2``, ``--repeat 2``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=int, default=200)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()

    from quadtune.commands.analyze import AnalyzeOptions
    from quadtune.commands.analyze_many import analyze_many

    opts = AnalyzeOptions(config=REPO / "configs" / "thesis_circle.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        logs = _make_logs(Path(tmp), args.logs)
        size_mb = logs[0].stat().st_size / 1e6

        def timed(jobs: int) -> tuple[float, float, object]:
            best, cpu, table = float("inf"), 0.0, None
            for _ in range(args.repeat):
                c0 = _cpu_s()
                t0 = time.perf_counter()
                res = analyze_many(logs, opts, jobs=jobs)
                wall = time.perf_counter() - t0
                if wall < best:
                    best, cpu = wall, _cpu_s() - c0
                table = res.table
            return best, cpu, table

        load0 = os.getloadavg()[0]
        one, cpu1, t1 = timed(1)
        many, cpun, tn = timed(args.jobs)
        load1 = os.getloadavg()[0]
    same = t1.equals(tn)  # type: ignore[attr-defined]
    print(f"{args.logs} logs of {size_mb:.2f} MB (simulated thesis_circle, 30 s)")
    print(f"load average before / after: {load0:.1f} / {load1:.1f} on {os.cpu_count()} CPUs")
    for name, wall, cpu in (("one process", one, cpu1), (f"{args.jobs} workers", many, cpun)):
        per = 1000 * wall / args.logs
        print(f"{name:12s} {wall:7.2f} s  ({per:.1f} ms/log, CPU {cpu:.1f} s)")
    print(
        f"ratio one / workers:  {one / many:7.2f}x  (target >= 1.7, 2 cores); tables equal: {same}"
    )


if __name__ == "__main__":
    main()
