"""Benchmark quadtune's simulator against RotorPy on the thesis circle, in one process.

Run: ``python benchmarks/bench_sim.py [--runs N] [--no-rotorpy-env] [--json]``.

quadtune flies ``configs/bench_circle.yaml`` (rigid body, 500 Hz control, 20 s, perfect
sensing); its time is ``sim_wall_s``, the simulation loop alone, in the compiled loop
(``quadtune.sim.compiled_run``, what ``simulate`` flies) and in the Python reference loop
(``quadtune.sim.reference_loop``, the same flight,
interpreted; the baseline of the compiled loop's own ratio). The same scenario is also flown with
``controller.ref_derivatives=zero`` (the PD form of the attitude law) for reference.

RotorPy (``pip install rotorpy``, in the ``bench`` extra) flies its own stack on the same task:
``SE3Control`` on the Crazyflie parameters, its default integrator (``solve_ivp`` RK45 per
step), a 0.4 m circle at 0.3 m/s (``freq = v / (2 pi r)``) at 500 Hz for 20 s, starting at rest
on the circle's first point. It runs through ``rotorpy.simulate.simulate`` with stub IMU and
mocap models that return nothing, which is a plain run without sensors nobody asked for; the
controller reads the true state in both simulators. It also times ``Environment(...).run()``,
RotorPy as its documentation runs it (its default IMU and mocap models included), as a
second, looser baseline; the target names the plain ``simulate()`` run. The timed
span is the ``simulate``/``run`` call alone. Without rotorpy installed, the comparison is skipped
with a message and the rest still runs.

Tracking error, the same definition for both: RMS over the second half of the run of the
horizontal distance to the reference circle, ``| |p_xy - c| - r |``, at each simulator's own
samples (quadtune's 50 Hz log, RotorPy's every step).

Also printed: where quadtune's time goes (cProfile of one run, top 10 by cumulative time) and
the wall time of ``quadtune --help`` in a subprocess.

Targets: RotorPy ``simulate()`` / quadtune wall time >= 300 at equal or better RMS (and the
Environment.run() ratio is printed too); ``quadtune --help`` <= 0.5 s.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import math
import pstats
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "bench_circle.yaml"

RADIUS_M = 0.4
SPEED_M_S = 0.3
CENTER_NE_M = (-0.65, 0.6)
HEIGHT_M = 0.85
RATE_HZ = 500.0
DURATION_S = 20.0

TARGET_RATIO = 300.0
TARGET_HELP_S = 0.5


def circle_rms_m(
    t_s: np.ndarray, xy_m: np.ndarray, center: tuple[float, float], radius: float, t_from_s: float
) -> float:
    """RMS of the horizontal distance to the circle over samples with t >= t_from_s."""
    keep = np.asarray(t_s) >= t_from_s - 1e-9
    xy = np.asarray(xy_m)[keep]
    d = np.hypot(xy[:, 0] - center[0], xy[:, 1] - center[1]) - radius
    return float(np.sqrt(np.mean(d * d)))


# --- quadtune ---------------------------------------------------------------------------------


def run_quadtune(overrides: tuple[str, ...] = (), compiled: bool = True) -> dict[str, Any]:
    """One quadtune run of the benchmark scenario (compiled loop, or the Python reference loop)."""
    from quadtune.config import load_config
    from quadtune.sim.reference_loop import simulate_reference
    from quadtune.sim.simulate import simulate

    scenario = load_config(CONFIG, overrides)
    _check_scenario(scenario)
    result = simulate(scenario) if compiled else simulate_reference(scenario)
    log = result.log
    tr = scenario.trajectory
    return {
        "sim_wall_s": result.sim_wall_s,
        "rms_xy_m": circle_rms_m(
            log["t_s"],
            log["pos_ned_m"][:, :2],
            tr.center_m,
            tr.radius_m,
            scenario.simulation.duration_s / 2,
        ),
        "diverged": result.diverged,
        "control_steps": result.control_steps,
        "samples": len(log["t_s"]),
    }


def _check_scenario(s: Any) -> None:
    """The benchmark compares like with like only if the file still says what RotorPy flies."""
    expected = {
        "trajectory.shape": (s.trajectory.shape, "circle"),
        "trajectory.radius_m": (s.trajectory.radius_m, RADIUS_M),
        "trajectory.center_m": (tuple(s.trajectory.center_m), CENTER_NE_M),
        "movement.v_ref_m_s": (s.movement.v_ref_m_s, SPEED_M_S),
        "movement.z_ref_m": (s.movement.z_ref_m, HEIGHT_M),
        "simulation.control_rate_hz": (s.simulation.control_rate_hz, RATE_HZ),
        "simulation.duration_s": (s.simulation.duration_s, DURATION_S),
        "simulation.model": (s.simulation.model, "rigid_body"),
    }
    for key, (got, want) in expected.items():
        if got != want:
            raise SystemExit(f"{CONFIG.name}: {key} is {got!r}; the benchmark expects {want!r}")


def profile_quadtune(top: int = 10) -> str:
    """cProfile of one run, the top entries by cumulative time, as text."""
    from quadtune.config import load_config
    from quadtune.sim.simulate import simulate

    scenario = load_config(CONFIG)
    prof = cProfile.Profile()
    prof.enable()
    simulate(scenario)
    prof.disable()
    out = io.StringIO()
    stats = pstats.Stats(prof, stream=out)
    stats.strip_dirs().sort_stats("cumulative").print_stats(top)
    text = out.getvalue()
    # keep the table, drop pstats' preamble of blank lines
    return "\n".join(line for line in text.splitlines() if line.strip())


# --- RotorPy ----------------------------------------------------------------------------------


class _NoSensor:
    """Stands in for RotorPy's IMU and mocap models: measures nothing, costs nothing."""

    with_artifacts = False

    def measurement(self, *args: Any, **kwargs: Any) -> dict[str, Any]:
        return {}


def _rotorpy_setup() -> dict[str, Any]:
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    freq_hz = SPEED_M_S / (2.0 * math.pi * RADIUS_M)
    center = np.array([CENTER_NE_M[0], CENTER_NE_M[1], HEIGHT_M])
    try:  # older RotorPy: a planar circle class
        from rotorpy.trajectories.circular_traj import CircularTraj

        traj = CircularTraj(center=center, radius=RADIUS_M, freq=freq_hz)
        traj_name = "CircularTraj"
    except ImportError:  # RotorPy 3: the 3D circle, flat in z
        from rotorpy.trajectories.circular_traj import ThreeDCircularTraj

        traj = ThreeDCircularTraj(
            center=center,
            radius=np.array([RADIUS_M, RADIUS_M, 0.0]),
            freq=np.array([freq_hz, freq_hz, 0.0]),
        )
        traj_name = "ThreeDCircularTraj (radius [r, r, 0])"
    hover_rad_s = math.sqrt(quad_params["mass"] * 9.81 / (4 * quad_params["k_eta"]))
    initial = {
        "x": np.asarray(traj.update(0.0)["x"], dtype=float),
        "v": np.zeros(3),
        "q": np.array([0.0, 0.0, 0.0, 1.0]),
        "w": np.zeros(3),
        "wind": np.zeros(3),
        "rotor_speeds": np.full(4, hover_rad_s),
    }
    vehicle = Multirotor(quad_params, initial_state=initial)
    return {
        "vehicle": vehicle,
        "controller": SE3Control(quad_params),
        "trajectory": traj,
        "trajectory_name": traj_name,
        "initial": initial,
        "integrator": vehicle.integrator_kwargs,
    }


def _rotorpy_result(
    wall_s: float, t_s: np.ndarray, x: np.ndarray, exit_status: Any, extra: dict[str, Any]
) -> dict[str, Any]:
    return {
        "wall_s": wall_s,
        "rms_xy_m": circle_rms_m(t_s, x[:, :2], CENTER_NE_M, RADIUS_M, DURATION_S / 2),
        "exit": getattr(exit_status, "value", str(exit_status)),
        "steps": len(t_s) - 1,
        **extra,
    }


def run_rotorpy_plain() -> dict[str, Any]:
    """RotorPy's simulate() with no sensor models."""
    from rotorpy.estimators.nullestimator import NullEstimator
    from rotorpy.simulate import simulate
    from rotorpy.wind.default_winds import NoWind
    from rotorpy.world import World

    s = _rotorpy_setup()
    world = World.empty((-3.0, 3.0, -3.0, 3.0, -3.0, 3.0))
    wall0 = time.perf_counter()
    out = simulate(
        world,
        s["initial"],
        s["vehicle"],
        s["controller"],
        s["trajectory"],
        NoWind(),
        _NoSensor(),
        _NoSensor(),
        NullEstimator(),
        DURATION_S,
        1.0 / RATE_HZ,
        0.25,
        False,
        terminate=False,
    )
    wall = time.perf_counter() - wall0
    t_s, state, exit_status = out[0], out[1], out[8]
    extra = {"trajectory": s["trajectory_name"], "integrator": s["integrator"]}
    return _rotorpy_result(wall, t_s, state["x"], exit_status, extra)


def run_rotorpy_env() -> dict[str, Any]:
    """RotorPy's Environment(...).run(), with the IMU and mocap models it always adds."""
    from rotorpy.environments import Environment

    s = _rotorpy_setup()
    env = Environment(
        vehicle=s["vehicle"],
        controller=s["controller"],
        trajectory=s["trajectory"],
        sim_rate=RATE_HZ,
    )
    wall0 = time.perf_counter()
    res = env.run(t_final=DURATION_S, terminate=False)
    wall = time.perf_counter() - wall0
    return _rotorpy_result(wall, res["time"], res["state"]["x"], res["exit"], {})


def rotorpy_version() -> str | None:
    try:
        from importlib.metadata import version

        import rotorpy  # noqa: F401
    except ImportError:
        return None
    try:
        return version("rotorpy")
    except Exception:
        return "unknown"


# --- start-up ---------------------------------------------------------------------------------


def time_help(runs: int = 5) -> dict[str, Any]:
    """Wall time of ``quadtune --help`` in a fresh interpreter (min and median of runs)."""
    exe = shutil.which("quadtune")
    cmd = [exe, "--help"] if exe else [sys.executable, "-m", "quadtune.cli", "--help"]
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        times.append(time.perf_counter() - t0)
        if proc.returncode != 0:
            raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}): {proc.stderr.strip()}")
    shown = " ".join([Path(cmd[0]).name, *cmd[1:]])
    return {
        "command": shown,
        "runs": runs,
        "min_s": min(times),
        "median_s": statistics.median(times),
    }


# --- report -----------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="quadtune runs (median reported)")
    ap.add_argument(
        "--no-rotorpy-env",
        dest="rotorpy_env",
        action="store_false",
        help="skip RotorPy's Environment.run() (its default sensors included)",
    )
    ap.add_argument("--no-rotorpy", action="store_true", help="skip the RotorPy comparison")
    ap.add_argument("--json", action="store_true", help="print the numbers as JSON at the end")
    args = ap.parse_args(argv)

    report: dict[str, Any] = {"config": str(CONFIG.relative_to(ROOT))}
    print(
        f"scenario: {report['config']} (rigid body, {RATE_HZ:g} Hz, {DURATION_S:g} s, "
        f"circle r={RADIUS_M:g} m at {SPEED_M_S:g} m/s)"
    )

    runs = [run_quadtune() for _ in range(max(1, args.runs))]
    qt = dict(
        runs[-1],
        sim_wall_s=statistics.median(r["sim_wall_s"] for r in runs),
        sim_wall_all_s=[round(r["sim_wall_s"], 4) for r in runs],
    )
    zero = run_quadtune(("controller.ref_derivatives=zero",))
    python = run_quadtune(compiled=False)
    report["quadtune"] = qt
    report["quadtune_ref_derivatives_zero"] = zero
    report["quadtune_python_loop"] = python

    rows = [
        ("quadtune (ref_derivatives=filtered)", qt["sim_wall_s"], qt["rms_xy_m"], qt["diverged"]),
        ("quadtune (ref_derivatives=zero)", zero["sim_wall_s"], zero["rms_xy_m"], zero["diverged"]),
        ("quadtune, Python loop (filtered)", python["sim_wall_s"], python["rms_xy_m"], None),
    ]

    version = None if args.no_rotorpy else rotorpy_version()
    rp = None
    if args.no_rotorpy:
        print("RotorPy: skipped (--no-rotorpy)")
    elif version is None:
        print(
            "RotorPy: not installed, comparison skipped "
            "(pip install rotorpy, or pip install -e '.[bench]')"
        )
    else:
        print(f"RotorPy {version}: running (takes a while) ...", flush=True)
        rp = run_rotorpy_plain()
        report["rotorpy"] = dict(rp, version=version)
        rows.append(
            (
                "RotorPy SE3Control, simulate(), no sensors",
                rp["wall_s"],
                rp["rms_xy_m"],
                None if rp["exit"].startswith("Timeout") else rp["exit"],
            )
        )
        if args.rotorpy_env:
            env = run_rotorpy_env()
            report["rotorpy_env"] = env
            rows.append(
                (
                    "RotorPy SE3Control, Environment.run()",
                    env["wall_s"],
                    env["rms_xy_m"],
                    None if env["exit"].startswith("Timeout") else env["exit"],
                )
            )

    print()
    print(f"{'simulator':44s} {'wall [s]':>9s} {'x real time':>11s} {'RMS XY [mm]':>12s}")
    for name, wall, rms_m, problem in rows:
        rt = DURATION_S / wall
        note = f"  ({problem})" if problem else ""
        print(f"{name:44s} {wall:9.3f} {rt:11.1f} {rms_m * 1e3:12.3f}{note}")
    if len(runs) > 1:
        print(
            f"  quadtune sim_wall_s of {len(runs)} runs: {qt['sim_wall_all_s']} (median above; "
            "wall times move with the machine's load, so compare runs on a quiet machine)"
        )
    compiled_ratio = python["sim_wall_s"] / qt["sim_wall_s"]
    report.setdefault("speed_ratios", {})["quadtune Python loop"] = compiled_ratio
    print(f"  compiled loop: {compiled_ratio:.1f}x quadtune's Python loop on the same flight")
    if rp is not None:
        print(
            f"  RotorPy: {rp['trajectory']}, integrator {rp['integrator']}, {rp['steps']} steps,"
            f" exit: {rp['exit']}"
        )
        rms_ok = qt["rms_xy_m"] <= rp["rms_xy_m"]
        print()
        # the baseline the target names: RotorPy's simulate() without sensor models
        baselines = [("simulate(), no sensors (the named baseline)", rp["wall_s"])]
        if "rotorpy_env" in report:
            # RotorPy as its Environment runs it, its default IMU and mocap models included
            baselines.append(("Environment.run()", report["rotorpy_env"]["wall_s"]))
        for name, wall in baselines:
            ratio = wall / qt["sim_wall_s"]
            report.setdefault("speed_ratios", {})[name] = ratio
            verdict = "met" if ratio >= TARGET_RATIO else "NOT met"
            print(
                f"speed ratio RotorPy {name} / quadtune: {ratio:.1f}x "
                f"(target >= {TARGET_RATIO:g}x: {verdict})"
            )
        print(f"RMS XY: quadtune {'equal or better' if rms_ok else 'WORSE'} than RotorPy's")

    print()
    print(
        "where quadtune's time goes (cProfile of one run, top 10 by cumulative time; "
        "profiling roughly triples the time):"
    )
    print(profile_quadtune(10))

    helps = time_help()
    report["help"] = helps
    verdict = "met" if helps["median_s"] <= TARGET_HELP_S else "NOT met"
    print()
    print(
        f"`{helps['command']}`: median {helps['median_s']:.3f} s, min {helps['min_s']:.3f} s"
        f" (target <= {TARGET_HELP_S:g} s: {verdict})"
    )

    if args.json:
        print(json.dumps(report, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
