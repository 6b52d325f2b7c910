"""Benchmark ``quadtune analyze`` (not a test): ``python benchmarks/bench_analyze.py``.

(a) ``analyze --json`` (in-process through the CLI app) against a bare pyulog parse
    ``ULog(path)`` of the same file, in the same run, on the largest shared log and on the
    largest shared flight log. Target: ratio <= 1.5. Also both as fresh processes (interpreter
    start-up and imports included), for information.
(b) Synthetic PX4-like logs written with quadtune's ULog writer at three sizes up to 100 MB
    (high-rate profile: 500 Hz rates/torque/thrust/motors, 250 Hz attitude, 100 Hz local
    position), each analysed in a fresh subprocess that reports wall time and peak RSS, with the
    same size's bare pyulog parse (its own subprocess) as the baseline. Peak memory is the
    child's VmHWM. Target: 100 MB in <= 10 s, <= 2 GB,
    cost per MB about constant (linear growth).

Options: ``--sizes 25,50,100`` (MB), ``--repeat 5``, ``--keep DIR`` to keep the synthetic logs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "tests" / "data" / "ulog-samples"
LARGEST = "px4v1.6era_real_bench_unarmed_dropouts.ulg"  # 4.05 MB, never armed: stops at exit 7
LARGEST_FLIGHT = "px4v1.8dev_sitl_quad_posctl_hover_old_actuator_controls.ulg"  # 2.99 MB

# bytes per second of the synthetic profile, measured from one written second (see _bytes_per_s)
_RATES_HZ = {
    "vehicle_angular_velocity": 500,
    "vehicle_torque_setpoint": 500,
    "vehicle_thrust_setpoint": 500,
    "actuator_motors": 500,
    "vehicle_attitude": 250,
    "vehicle_attitude_setpoint": 250,
    "vehicle_local_position": 100,
    "trajectory_setpoint": 50,
    "vehicle_status": 2,
    "vehicle_land_detected": 2,
}


def _min_time(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_shared(repeat: int) -> None:
    """(a) analyze --json against a bare ULog parse of the same file, same process."""
    from pyulog import ULog
    from typer.testing import CliRunner

    from quadtune.cli import app

    runner = CliRunner()
    print("(a) analyze --json vs bare pyulog ULog(path), best of", repeat)
    for name in (LARGEST, LARGEST_FLIGHT):
        path = SAMPLES / name
        size_mb = path.stat().st_size / 1e6

        def analyze(path=path):
            res = runner.invoke(app, ["analyze", str(path), "--json"])
            if res.exit_code not in (0, 7):
                raise SystemExit(f"analyze failed on {path}: {res.output}")

        analyze()  # warm up: imports, caches
        t_parse = _min_time(lambda path=path: ULog(str(path)), repeat)
        t_analyze = _min_time(analyze, repeat)
        print(
            f"  {name} ({size_mb:.2f} MB): pyulog {t_parse * 1e3:.1f} ms,"
            f" analyze --json {t_analyze * 1e3:.1f} ms, ratio {t_analyze / t_parse:.2f}"
        )
        # the same as fresh processes: interpreter start and imports included on both sides
        cli = [sys.executable, "-m", "quadtune.cli", "analyze", str(path), "--json"]
        bare = [sys.executable, "-c", "import sys; from pyulog import ULog; ULog(sys.argv[1])",
                str(path)]  # fmt: skip
        t_cli = _min_time(lambda cli=cli: subprocess.run(cli, capture_output=True), repeat)
        t_bare = _min_time(lambda bare=bare: subprocess.run(bare, capture_output=True), repeat)
        print(
            f"    as processes: python+pyulog {t_bare * 1e3:.0f} ms,"
            f" quadtune analyze --json {t_cli * 1e3:.0f} ms, ratio {t_cli / t_bare:.2f}"
        )


def synth_topics(duration_s: float):
    """PX4-like topics for a hover with slow drift, at the benchmark's rates."""
    import numpy as np

    from quadtune.core.frames import quat_from_euler
    from quadtune.ulog.px4_msgs import topic

    rng = np.random.default_rng(0)
    out = []
    for name, rate in _RATES_HZ.items():
        t = np.arange(0.0, duration_s, 1.0 / rate)
        n = t.size
        ts = (1_000_000 + np.round(t * 1e6)).astype(np.uint64)
        cols: dict = {"timestamp": ts}
        if name == "vehicle_local_position":
            cols |= {"x": 0.1 * np.sin(0.1 * t), "y": 0.1 * np.cos(0.1 * t), "z": np.full(n, -1.0),
                     "vx": 0.01 * np.cos(0.1 * t), "vy": -0.01 * np.sin(0.1 * t), "vz": np.zeros(n),
                     "xy_valid": np.ones(n), "z_valid": np.ones(n)}  # fmt: skip
        elif name == "trajectory_setpoint":
            cols |= {"position": np.column_stack([np.zeros(n), np.zeros(n), np.full(n, -1.0)])}
        elif name in ("vehicle_attitude", "vehicle_attitude_setpoint"):
            eul = rng.normal(0, 0.01, (n, 3))
            cols |= {"q" if name == "vehicle_attitude" else "q_d": quat_from_euler(eul)}
        elif name == "vehicle_status":
            cols |= {"arming_state": np.full(n, 2), "nav_state": np.full(n, 14)}
        elif name == "vehicle_land_detected":
            cols |= {"landed": (t < 2.0) | (t > duration_s - 2.0)}
        elif name == "actuator_motors":
            cols |= {"control": np.full((n, 12), 0.5)}
        elif name == "vehicle_thrust_setpoint":
            cols |= {
                "xyz": np.column_stack([np.zeros(n), np.zeros(n), -0.5 + rng.normal(0, 1e-3, n)])
            }
        else:
            cols |= {"xyz": rng.normal(0, 0.01, (n, 3))}
        out.append(topic(name, cols))
    return out


def _bytes_per_s() -> float:
    from quadtune.ulog.writer import write_ulog

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "one.ulg"
        write_ulog(p, synth_topics(10.0), start_timestamp_us=1_000_000)
        return p.stat().st_size / 10.0


_CHILD = r"""
import json, resource, sys, time
t0 = time.perf_counter()
from pyulog import ULog
from quadtune.commands.analyze import analyze_log
from quadtune.render.analyze import result_to_json
t_imp = time.perf_counter() - t0
path = sys.argv[1]
mode = sys.argv[2]
t0 = time.perf_counter()
if mode == "parse":
    ULog(path)
else:
    json.dumps(result_to_json(analyze_log(path)), allow_nan=False)
dt = time.perf_counter() - t0
# VmHWM, the peak RSS of this process image; ru_maxrss would also count the parent's pages
# copied at fork, up to the exec
try:
    with open("/proc/self/status") as fh:
        hwm = [ln for ln in fh if ln.startswith("VmHWM:")][0]
    rss_mb = int(hwm.split()[1]) / 1024
except (OSError, IndexError):
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"wall_s": dt, "import_s": t_imp, "peak_rss_mb": rss_mb}))
"""


def _child(path: Path, mode: str) -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, str(path), mode],
        capture_output=True, text=True, check=True, cwd=REPO,
    )  # fmt: skip
    return json.loads(proc.stdout.strip().splitlines()[-1])


def bench_sizes(sizes_mb: list[float], keep: Path | None) -> None:
    """(b) synthetic logs at several sizes: analysis wall time, peak memory, cost per MB."""
    from quadtune.ulog.writer import write_ulog

    bps = _bytes_per_s()
    print(f"(b) synthetic logs, {bps / 1e3:.0f} kB per flight second; one subprocess per run")
    d = keep or Path(tempfile.mkdtemp(prefix="qt_bench_"))
    d.mkdir(parents=True, exist_ok=True)
    try:
        for mb in sizes_mb:
            path = d / f"synth_{mb:g}MB.ulg"
            t0 = time.perf_counter()
            write_ulog(path, synth_topics(mb * 1e6 / bps), start_timestamp_us=1_000_000)
            t_write = time.perf_counter() - t0
            real_mb = path.stat().st_size / 1e6
            base = _child(path, "parse")
            res = _child(path, "analyze")
            print(
                f"  {real_mb:6.1f} MB: write {t_write:5.2f} s | pyulog {base['wall_s']:5.2f} s,"
                f" {base['peak_rss_mb']:6.0f} MB RSS | analyze {res['wall_s']:5.2f} s"
                f" ({res['wall_s'] / real_mb * 1e3:5.1f} ms/MB), {res['peak_rss_mb']:6.0f} MB RSS"
                f" | ratio {res['wall_s'] / base['wall_s']:.2f} (imports {res['import_s']:.2f} s)"
            )
    finally:
        if keep is None:
            for p in d.glob("*.ulg"):
                p.unlink()
            d.rmdir()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="25,50,100", help="synthetic sizes in MB")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--keep", type=Path, default=None, help="keep the synthetic logs here")
    args = ap.parse_args()
    os.environ.setdefault("MPLBACKEND", "Agg")
    bench_shared(args.repeat)
    bench_sizes([float(s) for s in args.sizes.split(",")], args.keep)


if __name__ == "__main__":
    main()
