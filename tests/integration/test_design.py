"""`quadtune design` end to end: the 0.4 m circle at 1.5 m/s, the envelope's honesty, refusals.

Accuracy thresholds are the task's: steady RMS cross-track <= 2 cm at speed with no tilt limit
or motor saturation in the steady window, and <= 2 mm at the thesis's 0.3 m/s. Flights are the
bundled 30 s thesis_circle runs (about 1 s each); the file takes about 25 s.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from quadtune.cli import app
from quadtune.commands.design import DesignOptions, run_design, settle_pole
from quadtune.config import load_config
from quadtune.core import transient
from quadtune.sim.metrics import compute_metrics
from quadtune.sim.simulate import simulate

ROOT = Path(__file__).resolve().parents[2]
THESIS = ROOT / "configs" / "thesis_circle.yaml"
runner = CliRunner()
JSON_KEYS = {
    "config", "feasible", "refusal", "max_speed_m_s", "binding_constraint", "gains",
    "controller", "settle_time_s", "min_settle_time_s", "attitude_pole_1_s",
    "position_pole_1_s", "pole_limits_1_s", "torque_noise_std_nm", "regions", "predicted",
    "verify", "optimize", "offboard", "written",
}  # fmt: skip


def design(*args: object) -> tuple[int, dict]:
    res = runner.invoke(app, ["design", *map(str, args), "--json"])
    return res.exit_code, json.loads(res.stdout)


def steady(config: Path, *overrides: str) -> dict:
    """Fly a config; metrics plus tilt-limit and motor-saturation seconds in the steady window."""
    s = load_config(config, overrides)
    sim = simulate(s)
    m = compute_metrics(sim, s.controller.type)
    t = sim.log["t_s"]
    sel = t >= m["steady_window_s"][0]
    motors = sim.log["motor_thrust_n"][sel]
    fmax = s.vehicle.motor_max_thrust_n
    ref = sim.log["euler_ref_rad"][sel]
    tilt = np.degrees(np.arccos(np.cos(ref[:, 0]) * np.cos(ref[:, 1])))
    dt = 1.0 / s.simulation.log_rate_hz
    m["tilt_limit_steady_s"] = float((tilt >= s.controller.tilt_max_deg - 1e-6).sum() * dt)
    m["motors_saturated_steady_s"] = float(
        np.any((motors >= fmax - 1e-9) | (motors <= 1e-9), axis=1).sum() * dt
    )
    return m


@pytest.fixture(scope="module")
def written_1p5(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    cfg = tmp_path_factory.mktemp("design") / "thesis_circle.yaml"
    shutil.copy(THESIS, cfg)
    code, doc = design(THESIS, "--speed", 1.5, "--write", cfg, "--verify")
    assert code == 0, doc
    return cfg, doc


def test_the_circle_at_1p5_m_s_flies_within_2_cm_from_the_written_config(written_1p5) -> None:
    cfg, doc = written_1p5
    assert doc.keys() == JSON_KEYS
    assert doc["feasible"] and doc["refusal"] is None
    m = steady(cfg)
    assert m["diverged"] is None
    assert m["rms_xy_m"] <= 0.02
    assert m["tilt_limit_steady_s"] == 0.0 and m["motors_saturated_steady_s"] == 0.0
    # --verify flew the same thing; the linear prediction is within a factor 1.5 of it here
    v = doc["verify"]
    assert v["within_tolerance"] and v["rms_xy_m"]["simulated"] == pytest.approx(m["rms_xy_m"])
    assert 1 / 1.5 < v["rms_xy_m"]["predicted"] / v["rms_xy_m"]["simulated"] < 1.5
    assert abs(v["peak_tilt_deg"]["predicted"] - v["peak_tilt_deg"]["simulated"]) < 1.0
    # one measured settle time: simulate's number, finite and near the guaranteed one
    settle = v["settle_time_s"]
    assert settle["simulated"] == m["settle_time_s"]
    assert settle["guaranteed"] == m["settle_time_guaranteed_s"]
    assert settle["guaranteed"] <= settle["simulated"] < 2 * settle["guaranteed"]


def test_the_shipped_fast_scenario_is_what_design_writes(written_1p5) -> None:
    cfg, _ = written_1p5
    fast = load_config(ROOT / "configs" / "thesis_circle_fast.yaml")
    assert fast == load_config(cfg)


def test_write_keeps_comments_and_backs_up_first(written_1p5) -> None:
    cfg, doc = written_1p5
    text = cfg.read_text()
    assert "# the thesis's flight gains (1/s)" in text  # a comment of the original
    assert "ref_derivatives: analytic" in text
    backup = Path(doc["written"]["backup"])
    assert backup.read_text() == THESIS.read_text()
    s = load_config(cfg)
    assert s.movement.v_ref_m_s == 1.5
    assert s.gains.k_f == pytest.approx(doc["gains"]["k_f"], abs=1e-4)
    assert s.controller.position_delay_s == pytest.approx(0.03)


def test_the_envelope_is_honest_at_its_maximum_and_breaks_10_percent_above() -> None:
    code, doc = design(THESIS, "--speed", 1.5)
    v_max = doc["max_speed_m_s"]
    assert code == 0 and doc["binding_constraint"] == "tilt"
    gains = [f"gains.{k}={v!r}" for k, v in doc["gains"].items()]
    ctrl = ["controller.ref_derivatives=analytic", "controller.position_delay_s=0.03"]
    short = "simulation.duration_s=15"  # ten laps after the approach
    at_max = steady(THESIS, *gains, *ctrl, short, f"movement.v_ref_m_s={v_max!r}")
    assert at_max["rms_xy_m"] <= 0.02
    assert at_max["tilt_limit_steady_s"] == 0.0 and at_max["motors_saturated_steady_s"] == 0.0
    # 10 % above: refused, and flying it anyway puts the tilt cap on for most of the lap
    code, refused = design(THESIS, "--speed", 1.1 * v_max)
    assert code == 20 and not refused["feasible"]
    assert refused["binding_constraint"] == "tilt"
    assert refused["max_speed_m_s"] == pytest.approx(v_max, rel=1e-3)
    above = steady(THESIS, *gains, *ctrl, short, f"movement.v_ref_m_s={1.1 * v_max!r}")
    assert above["tilt_limit_steady_s"] > 0.5 * (15.0 - above["steady_window_s"][0])


def test_0p3_m_s_does_not_regress(tmp_path: Path) -> None:
    cfg = tmp_path / "c.yaml"
    shutil.copy(THESIS, cfg)
    code, _ = design(cfg, "--speed", 0.3, "--write", cfg)
    assert code == 0
    assert steady(cfg)["rms_xy_m"] <= 0.002


def test_infeasible_speed_is_refused_with_the_binding_constraint(tmp_path: Path) -> None:
    cfg = tmp_path / "c.yaml"
    shutil.copy(THESIS, cfg)
    before = cfg.read_bytes()
    res = runner.invoke(app, ["design", str(cfg), "--speed", "2.0", "--write", str(cfg)])
    assert res.exit_code == 20
    assert "error:" in res.stderr and "tilt budget" in res.stderr and "1.528" in res.stderr
    assert cfg.read_bytes() == before and not list(tmp_path.glob("*.bak"))
    code, doc = design(cfg, "--speed", 2.0)
    assert code == 20 and doc["gains"]["k_f"] > 0 and doc["binding_constraint"] == "tilt"


def test_a_settle_time_faster_than_separation_allows_is_refused() -> None:
    code, doc = design(THESIS, "--settle-time", 0.5)
    assert code == 20 and doc["binding_constraint"] == "time_scale_separation"
    assert doc["min_settle_time_s"] == pytest.approx(1.2808, abs=1e-3)
    # the text's envelope line names the budget that bounds the speed, not the refusal
    res = runner.invoke(app, ["design", str(THESIS), "--settle-time", "0.5"])
    assert res.exit_code == 20 and "time-scale separation" in res.stderr
    assert "speed envelope for the whole path: 1.528 m/s (tilt binds)" in res.stdout
    code, slow = design(THESIS, "--settle-time", 3.0)
    assert code == 0 and slow["settle_time_s"] == 3.0
    assert slow["position_pole_1_s"] < doc["position_pole_1_s"]


def test_settle_pole_solves_the_alpha_equals_k_closed_form() -> None:
    for s in (0.7, 1.28, 4.0):
        p = settle_pole(s, 0.05)
        assert float(transient.second_order(s, 1.0, 0.0, p, p)) == pytest.approx(0.05, abs=1e-10)
        assert (1 + p * s) * math.exp(-p * s) == pytest.approx(0.05, abs=1e-10)


def test_piecewise_speed_has_an_envelope_per_region() -> None:
    r = run_design(ROOT / "configs" / "superellipse_regions.yaml", (), DesignOptions())
    names = [x.region for x in r.regions]
    assert names[0] == "default" and len(names) >= 2
    for x in r.regions:
        assert x.max_speed_m_s > 0 and x.binding_constraint in {
            "tilt",
            "thrust",
            "torque",
            "tracking",
        }


def test_bad_write_path_or_another_law_is_refused_before_the_work(tmp_path: Path) -> None:
    res = runner.invoke(app, ["design", str(THESIS), "--write", str(tmp_path / "nope.yaml")])
    assert res.exit_code == 2
    assert res.stderr.strip().startswith("error:") and "nope.yaml" in res.stderr
    res = runner.invoke(app, ["design", str(THESIS), "--set", "controller.type=se3"])
    assert res.exit_code == 2 and "controller.type" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_optimize_refines_within_the_bounds_and_keeps_the_budgets() -> None:
    over = ("simulation.duration_s=5",)
    opts = DesignOptions(speed_m_s=1.5, optimize=True, optimize_evaluations=4)
    r = run_design(THESIS, over, opts)
    o = r.optimize
    assert o is not None and 1 < o["evaluations"] <= 5  # Nelder-Mead may finish its simplex
    assert o["cost_best"] <= o["cost_start"]
    assert r.attitude_pole_1_s <= r.pole_limits.binding()[1] + 1e-9
    assert r.position_pole_1_s <= r.attitude_pole_1_s / 3 + 1e-9
    assert r.feasible and all(b.ratio <= 1 for b in r.regions[0].budgets.values())


def test_for_fly_the_pole_keeps_the_phase_margin_and_the_estimate_sets_the_floor() -> None:
    """sih_circle has PX4's identified tilt response, so design is for fly: the pole is the
    fastest with 30 deg of phase margin through PX4's loop, below the config's own 3/s (16 deg),
    and the EKF2 model's floor, not the law's own error, is what is left."""
    code, doc = design("sih_circle")
    assert code == 0
    off = doc["offboard"]
    assert off["attitude_source"] == "offboard.attitude_time_constant_s"
    assert doc["position_pole_1_s"] == pytest.approx(off["fastest_pole_1_s"])
    assert doc["gains"]["k_f"] == pytest.approx(doc["position_pole_1_s"], abs=1e-3)
    assert off["margins"]["phase_margin_deg"] >= 30.0
    assert off["config_pole_1_s"] == 3.0
    assert 0.0 < off["config_margins"]["phase_margin_deg"] < 30.0
    assert off["floor_set_by"] == "estimate"
    assert off["estimate_floor_m"] > 100 * off["law_error_m"]
    _, ideal = design("sih_circle", "--estimator", "ideal")
    assert ideal["offboard"]["estimate_floor_m"] == 0.0
    assert ideal["offboard"]["floor_set_by"] == "law"


def test_the_simulator_design_is_not_for_fly_unless_asked() -> None:
    _, doc = design("thesis_circle")
    assert doc["offboard"] is None
    _, asked = design("thesis_circle", "--offboard")
    assert asked["offboard"]["attitude_source"].startswith("1 / MC_ROLL_P")
    # PX4's 0.25 s attitude loop, with no lead, is a slower inner loop than the simulator's
    assert asked["position_pole_1_s"] < doc["position_pole_1_s"]
    assert asked["offboard"]["margins"]["phase_margin_deg"] >= 30.0
