"""The compiled closed loop flies the same flights as the Python reference loop, and batches
of runs.

Tolerance: the two loops run the same operations in the same order (core's scalar functions,
compiled or interpreted). They differ only where numba's math differs from CPython's in the
last bit (``x ** 3`` by multiplication instead of ``pow``, ``hypot``), observed at most 5e-13
over a 30 s flight; 1e-9 (m, m/s, rad, N, N m) leaves room for that and catches any real
difference, which shows at 1e-4 or more within a control period.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from quadtune.config import load_config
from quadtune.core import expr
from quadtune.core.errors import ConfigError
from quadtune.core.trajectory import _nearest_on_polyline, build_curve
from quadtune.resources import bundled_dir, bundled_scenarios
from quadtune.sim import compiled_run, polyline
from quadtune.sim.batch import run_batch
from quadtune.sim.ideal_loop import fly_ideal
from quadtune.sim.metrics import compute_metrics
from quadtune.sim.reference_loop import simulate_reference
from quadtune.sim.simulate import fly_with, simulate

TOL = 1e-9
GUSTS = [
    "disturbances.wind.drag_coeff_n_s_m=0.3",
    "disturbances.wind.gust_std_m_s=0.5",
    "disturbances.wind.mean_ned_m_s=[1,0,0]",
]


def _both(name: str, overrides: list[str]) -> tuple:
    s = load_config(bundled_dir() / f"{name}.yaml", overrides)
    assert compiled_run.supported(s)
    return simulate_reference(s), simulate(s)


def _assert_same_flight(a, b) -> None:  # type: ignore[no-untyped-def]
    assert a.log.keys() == b.log.keys()
    for key in a.log:
        assert a.log[key].shape == b.log[key].shape, key
        np.testing.assert_allclose(b.log[key], a.log[key], rtol=0, atol=TOL, err_msg=key)
    assert a.limits == b.limits
    assert a.motor_saturation == b.motor_saturation
    assert a.diverged == b.diverged
    assert a.control_steps == b.control_steps


@pytest.mark.parametrize("name", bundled_scenarios())
def test_compiled_loop_flies_every_shipped_scenario_like_the_python_loop(name: str) -> None:
    _assert_same_flight(*_both(name, []))


@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        # gusts, wind drag, a delayed noisy attitude sensor
        ("thesis_circle", ["simulation.duration_s=4", *GUSTS, "sensors.attitude.delay_s=0.01"]),
        # the thesis model with a CoM offset and a delayed, noisy position sensor
        (
            "thesis_sim",
            [
                "simulation.duration_s=4",
                "disturbances.com_offset_frd_m=[0.004,-0.003,0]",
                "sensors.position.pos_noise_std_m=0.001",
                "sensors.position.delay_s=0.01",
            ],
        ),
        # tilt, thrust and motor saturation
        (
            "thesis_circle",
            [
                "simulation.duration_s=4",
                "movement.v_ref_m_s=3",
                "vehicle.motor_max_thrust_n=3",
                "initial.euler_deg=[20,10,30]",
            ],
        ),
        # the PD form of the attitude law, with a trim and a polygon region
        (
            "bench_circle",
            [
                "simulation.duration_s=3",
                "controller.ref_derivatives=zero",
                "trim.torque_frd_nm=[0.001,-0.002,0.0005]",
                "movement.regions=[{kind: polygon, vertices_m: [[-1,0],[0,0],[0,1.5]],"
                " z_ref_m: 1.0}]",
            ],
        ),
        # the analytic reference derivatives (4th-order tape), tangent yaw and regions
        (
            "superellipse_regions",
            ["simulation.duration_s=3", "controller.ref_derivatives=analytic"],
        ),
        ("ellipse_tangent_yaw", ["simulation.duration_s=3", "controller.ref_derivatives=analytic"]),
        # the law's prediction over the position delay, on the thesis model with analytic refs
        (
            "thesis_sim",
            [
                "simulation.duration_s=3",
                "controller.position_delay_s=0.01",
                "controller.ref_derivatives=analytic",
                "sensors.position.delay_s=0.01",
            ],
        ),
        # the SE(3) baseline, tangent yaw, a region, noise
        ("ellipse_tangent_yaw", ["simulation.duration_s=3", "controller.type=se3"]),
        (
            "superellipse_regions",
            [
                "simulation.duration_s=3",
                "controller.type=se3",
                *GUSTS,
                "sensors.position.pos_noise_std_m=0.002",
            ],
        ),  # fmt: skip
        ("thesis_sim", ["simulation.duration_s=3", "controller.type=se3"]),
        # a divergence: stops at the same step with the same reason
        (
            "thesis_circle",
            [
                "gains.k_roll=0.01",
                "gains.alpha_roll=0.01",
                "initial.euler_deg=[40,0,0]",
                "simulation.bound_m=5",
            ],
        ),
    ],
)
def test_compiled_loop_covers_noise_delay_gusts_saturation_and_divergence(
    name: str, overrides: list[str]
) -> None:
    a, b = _both(name, overrides)
    _assert_same_flight(a, b)
    if "simulation.bound_m=5" in overrides:
        assert b.diverged and "bounding box" in b.diverged
    if "vehicle.motor_max_thrust_n=3" in overrides:
        assert b.motor_saturation["steps"] > 0 and b.limits["tilt"]["steps"] > 0


def test_the_ideal_model_flies_its_own_loop() -> None:
    s = load_config(
        bundled_dir() / "thesis_circle.yaml", ["simulation.model=ideal", "simulation.duration_s=1"]
    )
    assert not compiled_run.supported(s)
    auto, ideal = simulate(s), fly_with(s, fly_ideal)
    np.testing.assert_array_equal(auto.log["pos_ned_m"], ideal.log["pos_ned_m"])
    with pytest.raises(ConfigError, match="compiled loop"):
        fly_with(s, compiled_run.fly_scenario)
    with pytest.raises(ConfigError, match="reference loop"):
        simulate_reference(s)


def test_a_point_where_grad_f_vanishes_stops_both_loops_alike() -> None:
    s = load_config(
        bundled_dir() / "expression_offset_circle.yaml",
        ["initial.pos_ned_m=[-0.65,0.6,-0.5]", "simulation.duration_s=1"],
    )
    for fly in (simulate_reference, simulate):
        with pytest.raises(ConfigError, match="grad f = 0"):
            fly(s)


FORMULAS = [
    "sqrt((x + 0.65)**2 + (y - 0.6)**2) - 0.4",
    "x**3 / 7 + sin(y) * cos(x) - tan(0.1 * x) + exp(-y * y) + log(2 + x * x)",
    "atan(x) + atan2(y, 2.5 + x) + hypot(x, y) * tanh(y) + sinh(0.3 * x) - cosh(0.2 * y)",
    "abs(x - 0.3)**2.5 + abs(y)**4 - 1 + 0 * e + pi * y / 10",
]


@pytest.mark.parametrize("formula", FORMULAS)
def test_generated_tape_equals_the_interpreted_tape(formula: str) -> None:
    node = expr.parse(formula)
    fx, fy = expr.diff(node, "x"), expr.diff(node, "y")
    nodes = (node, fx, fy, expr.diff(fx, "x"), expr.diff(fx, "y"), expr.diff(fy, "y"))
    interpreted = expr.compile_tape(nodes)
    source, consts = expr.tape_source(nodes)
    # only the tape's own names, fixed operators and calls; no text of the formula
    words = set(re.findall(r"[A-Za-z_][A-Za-z_0-9]*", source))
    allowed = {"def", "tape", "x", "y", "c", "out", "math", "abs", "if", "else"}
    assert words <= allowed | set(expr.FUNCTIONS) | set(expr.FUNCTIONS2) | {
        f"v{i}" for i in range(10_000)
    }
    # the formula's constants live in c, not in the text (sign() is written with 0.0 and 1.0)
    assert set(re.findall(r"\d+\.\d+", source)) <= {"0.0", "1.0"}

    compiled, c = compiled_run.compiled_tape(nodes)
    np.testing.assert_array_equal(c, consts)
    out = np.zeros(6)
    rng = np.random.default_rng(3)
    for x, y in rng.uniform(-2, 2, size=(50, 2)):
        compiled(float(x), float(y), c, out)
        np.testing.assert_allclose(out, interpreted(float(x), float(y)), rtol=1e-13, atol=1e-13)


def test_formulas_differing_only_in_numbers_share_one_compiled_tape() -> None:
    def tape(radius: float):  # type: ignore[no-untyped-def]
        s = load_config(bundled_dir() / "bench_circle.yaml", [f"trajectory.radius_m={radius}"])
        return compiled_run.compiled_tape(build_curve(s.trajectory).nodes)

    (fa, ca), (fb, cb) = tape(0.4), tape(0.7)
    assert fa is fb and not np.array_equal(ca, cb)


def test_compiled_polyline_search_gives_the_numpy_feet_bit_for_bit() -> None:
    s = load_config(bundled_dir() / "superellipse_regions.yaml")
    poly = build_curve(s.trajectory).points_m
    rng = np.random.default_rng(5)
    near = poly[rng.integers(0, len(poly), 100)] + rng.normal(0, 0.02, (100, 2))
    pts = np.vstack([near, rng.uniform(-4, 4, (100, 2))])
    np.testing.assert_array_equal(
        polyline.nearest_on_polyline(poly, pts), _nearest_on_polyline(poly, pts)
    )


def _key(metrics: dict) -> str:
    return json.dumps({k: v for k, v in metrics.items() if k != "sim_wall_s"}, sort_keys=True)


def test_batch_results_do_not_depend_on_batching_and_equal_metrics_json() -> None:
    path = bundled_dir() / "thesis_circle.yaml"
    base = ["simulation.duration_s=4", *GUSTS]
    scenarios = [
        load_config(path, [*base, f"simulation.seed={seed}", f"gains.k_f={k_f}"])
        for seed, k_f in ((1, 2.0), (2, 2.5), (3, 3.0), (1, 2.0))
    ]
    flip = ["gains.k_roll=0.01", "gains.alpha_roll=0.01", "initial.euler_deg=[40,0,0]"]
    scenarios.append(load_config(path, [*flip, "simulation.bound_m=5"]))
    scenarios.append(load_config(path, ["controller.type=se3", "simulation.duration_s=2"]))
    together = run_batch(scenarios, threads=2)
    apart = [run_batch([s], threads=1)[0] for s in reversed(scenarios)][::-1]
    assert [_key(r.metrics) for r in together] == [_key(r.metrics) for r in apart]
    assert [r.diverged for r in together] == [r.diverged for r in apart]
    assert _key(together[0].metrics) == _key(together[3].metrics)  # same scenario, same row
    assert _key(together[0].metrics) != _key(together[1].metrics)
    assert together[4].diverged and "bounding box" in together[4].diverged
    assert together[4].metrics["diverged"] == together[4].diverged
    for run, s in zip(together, scenarios, strict=True):
        assert _key(run.metrics) == _key(compute_metrics(simulate(s), s.controller.type))
        assert run.wall_s > 0.0


def test_a_run_that_cannot_fly_is_a_result_not_an_exception() -> None:
    path = bundled_dir() / "expression_offset_circle.yaml"
    bad = load_config(path, ["initial.pos_ned_m=[-0.65,0.6,-0.5]", "simulation.duration_s=1"])
    good = load_config(path, ["simulation.duration_s=1"])
    runs = run_batch([bad, good], threads=2)
    assert runs[0].metrics == {} and runs[0].diverged and "grad f = 0" in runs[0].diverged
    assert runs[1].diverged is None and runs[1].metrics["rms_xy_m"] > 0.0
