"""``quadtune identify`` on real PX4 SIH logs (tests/data/px4_sih) and on every shared log.

The SIH vehicle's truth: hover thrust 9.80665 / 20 = 0.490, linear drag SIH_KDV = 1.0 N s/m,
motor time constant SIH_T_TAU = 0.05 s. The attitude lag has no parameter to compare with;
it is compared with the lag the same flight's commanded 1 Hz attitude sinusoids show, measured
here independently (a sine fit to setpoint and response, :func:`sine_time_lag_s`) in the
windows the flight's sidecar names. The tolerances are the issue's: 2 % (hover), 25 % (drag,
lag); the motor lag 25 %.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from quadtune.cli import app
from quadtune.core.frames import euler_from_quat
from quadtune.estimate.lag import sine_time_lag_s
from quadtune.ulog.reader import load_flight

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data" / "px4_sih"
EXCITE = DATA / "sih_excite_short.ulg"
CIRCLE = DATA / "sih_circle_v1p2.ulg"
CONFIG = ROOT / "configs" / "sih_circle.yaml"
runner = CliRunner()


def _identify(*args: object):
    return runner.invoke(app, ["identify", *map(str, args)])


@pytest.fixture(scope="module")
def excite(tmp_path_factory):
    out = tmp_path_factory.mktemp("identify")
    res = _identify(EXCITE, "--config", CONFIG, "--json", "--plot", out)
    assert res.exit_code == 0, res.stderr
    return json.loads(res.stdout), out


def _sine_lag_s(axis: int) -> list[float]:
    """The lag of each commanded sinusoid on ``axis`` (0 roll, 1 pitch), one per window."""
    meta = json.loads(EXCITE.with_suffix(".json").read_text())
    log = load_flight(EXCITE)
    name = ("roll", "pitch")[axis]
    out = []
    for w in meta["windows"]:
        if not w["name"].startswith(f"sine_{name}_"):
            continue
        f = w["freq_hz"]
        t = np.arange(w["t0_s"] + 1.0 / f, w["t1_s"], 0.005)  # after the first cycle
        i = np.searchsorted(log.q_sp.t_s, t, side="right") - 1
        sp = euler_from_quat(log.q_sp.values[i])[:, axis]
        q = np.column_stack([np.interp(t, log.q_att.t_s, log.q_att.values[:, k]) for k in range(4)])
        att = euler_from_quat(q / np.linalg.norm(q, axis=1, keepdims=True))[:, axis]
        out.append(sine_time_lag_s(t, sp, att, f)[0])
    assert out, "the sidecar names no sinusoid window"
    return out


def test_hover_thrust_within_2_percent_of_the_true_0490(excite):
    doc, _ = excite
    h = doc["hover_thrust"]
    assert h["value"] == pytest.approx(0.490, rel=0.02)
    lo, hi = h["ci_95"]
    assert lo < h["value"] < hi and h["n_samples"] >= 10
    assert h["mpc_thr_hover"] == pytest.approx(0.5)


def test_drag_within_25_percent_of_sih_kdv(excite):
    doc, _ = excite
    d = doc["drag_coeff_n_s_m"]
    assert d["value"] == pytest.approx(1.0, rel=0.25)
    assert d["ci_95"][0] < d["value"] < d["ci_95"][1]
    assert d["mass_kg"] == 1.0 and d["time_above_speed_s"] >= 2.0


@pytest.mark.parametrize(("axis", "name"), [(0, "roll"), (1, "pitch")])
def test_attitude_lag_within_25_percent_of_the_commanded_sinusoids_lag(excite, axis, name):
    doc, _ = excite
    lag = doc["attitude_lag_s"][name]
    measured = _sine_lag_s(axis)
    for m in measured:
        assert lag["value"] == pytest.approx(m, rel=0.25), (lag, measured)
    assert lag["ci_95"][0] < lag["value"] < lag["ci_95"][1]
    assert lag["time_constant_s"] + lag["dead_time_s"] == pytest.approx(lag["value"])


def test_every_axis_has_a_value_or_a_reason_and_the_rate_loops_a_step_response(excite):
    doc, _ = excite
    for axis in ("roll", "pitch", "yaw"):
        lag = doc["attitude_lag_s"][axis]
        assert (lag["value"] is None) != (lag["reason"] is None)
        step = doc["rate_step_response"][axis]
        assert step["rise_time_s"] is not None and step["frames_used"] > 0
        assert {"final_value", "overshoot_pct", "settling_time_s"} <= set(step)
    for axis in ("roll", "pitch"):  # steps on these axes: a response that settles near 1
        assert doc["rate_step_response"][axis]["final_value"] == pytest.approx(1.0, abs=0.3)


def test_motor_time_constant_within_25_percent_of_sih_t_tau(excite):
    doc, _ = excite
    assert doc["motor_time_constant_s"]["value"] == pytest.approx(0.05, rel=0.25)


def test_plots_are_written(excite):
    doc, out = excite
    names = sorted(Path(p).name for p in doc["plots"])
    assert names == ["attitude_lag.png", "rate_step_response.png"]
    assert all((out / n).stat().st_size > 10_000 for n in names)


def test_a_circle_without_hover_or_fast_legs_says_why(tmp_path):
    res = _identify(CIRCLE, "--json")
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["hover_thrust"]["value"] is None
    assert doc["hover_thrust"]["reason"].startswith("no steady hover")
    assert doc["drag_coeff_n_s_m"]["value"] is None
    assert "no steady forward flight" in doc["drag_coeff_n_s_m"]["reason"]
    assert doc["attitude_lag_s"]["roll"]["value"] == pytest.approx(0.25, rel=0.25)


def test_write_puts_the_model_into_the_config_with_provenance_and_a_backup(tmp_path):
    from quadtune.config import load_config

    cfg = tmp_path / "sih.yaml"
    shutil.copyfile(CONFIG, cfg)
    res = _identify(EXCITE, "--write", cfg)
    assert res.exit_code == 0, res.stderr
    s = load_config(cfg)
    assert s.trim.hover_thrust == pytest.approx(0.490, rel=0.02)
    off = s.offboard
    # PX4's tilt response T + d (about 1 / MC_ROLL_P = 0.25 s), counted once: the lead takes
    # T - lead_filter_s of it, the prediction the rest
    total = off.attitude_time_constant_s + off.attitude_dead_time_s
    assert total == pytest.approx(0.25, rel=0.25)
    assert off.lead_s == pytest.approx(off.attitude_time_constant_s - off.lead_filter_s, abs=1e-4)
    assert off.lead_s + off.lag_s == pytest.approx(total, abs=2e-4)
    assert off.drag_coeff_n_s_m == s.disturbances.wind.drag_coeff_n_s_m
    assert s.vehicle.motor_time_constant_s == pytest.approx(0.05, rel=0.25)
    assert (s.sitl.px4.MC_ROLL_P, s.sitl.px4.MC_PITCH_P) == (4.0, 4.0)  # the log's, not 6.5
    # the stand-in's 1 / MC_ROLL_P loop gets the rest of PX4's phase as a delay
    assert 0.0 < s.sitl.attitude_delay_s < total
    text = cfg.read_text()
    assert text.count(f"# identified from {EXCITE.name}") == 9
    assert len(list(tmp_path.glob("sih.yaml.*.bak"))) == 1
    assert "next: quadtune design" in res.stdout


def test_write_refuses_a_read_only_config_before_any_work(tmp_path):
    cfg = tmp_path / "ro.yaml"
    shutil.copyfile(CONFIG, cfg)
    cfg.chmod(0o444)
    res = _identify(EXCITE, "--write", cfg)
    assert res.exit_code == 2
    assert res.stderr.splitlines() == [res.stderr.strip()] and "read-only" in res.stderr


def test_window_limits_every_estimate(tmp_path):
    res = _identify(EXCITE, "--json", "--window", "30:40")
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    assert all(a >= 30 and b <= 40 for a, b in doc["flying_s"])
    assert doc["hover_thrust"]["reason"].endswith("in --window")


def _all_logs(root: Path) -> list[Path]:
    return sorted(root.glob("*.ulg")) + sorted((root / "bad_input").glob("*.ulg"))


def test_every_shared_log_gives_results_or_one_line_per_estimate(ulog_samples):
    for path in _all_logs(ulog_samples):
        res = _identify(path, "--json", "--config", CONFIG)
        assert "Traceback" not in res.stderr + res.stdout, path
        lines = res.stderr.splitlines()
        assert all(re.match(r"(warning|error): ", x) for x in lines), (path, lines)
        assert res.exit_code in (0, 4, 5, 7), (path, res.exit_code, res.stderr)
        if res.exit_code in (4, 5):  # not a ULog, no data: one error line, nothing else
            assert res.stdout == "" and len(lines) == 1 and lines[0].startswith("error: ")
            continue
        doc = json.loads(res.stdout)
        estimates = [doc["hover_thrust"], doc["drag_coeff_n_s_m"], doc["motor_time_constant_s"]]
        estimates += list(doc["attitude_lag_s"].values())
        for e in estimates:
            assert (e["value"] is None) != (e["reason"] is None), (path, e)
            assert e["reason"] is None or "\n" not in e["reason"]
        if res.exit_code == 7:  # never flew: every estimate says why, then one error line
            assert all(e["value"] is None for e in estimates)
            assert lines[-1].startswith("error: ") and "never armed" in lines[-1]


def test_a_steady_hover_log_gives_the_hover_and_says_why_for_the_rest(trim_hover_log):
    path = trim_hover_log("hover.ulg")
    res = _identify(path, "--json")
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["hover_thrust"]["value"] is not None
    assert "no steady forward flight" in doc["drag_coeff_n_s_m"]["reason"]
    for axis in ("roll", "pitch", "yaw"):
        assert doc["attitude_lag_s"][axis]["reason"]  # a still hover: no manoeuvres


def test_missing_topics_give_one_line_each_not_a_failure(trim_hover_log):
    path = trim_hover_log("bare.ulg", omit=("vehicle_attitude_setpoint", "vehicle_thrust_setpoint"))
    res = _identify(path, "--json")
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    assert "vehicle_attitude_setpoint" in doc["attitude_lag_s"]["roll"]["reason"]
    assert doc["hover_thrust"]["reason"] and doc["drag_coeff_n_s_m"]["reason"]
    assert "vehicle_rates_setpoint" in doc["rate_step_response"]["roll"]["reason"]


def test_a_never_armed_log_prints_the_reasons_then_exits_7(synthetic_flight):
    path = synthetic_flight("bench.ulg", armed_s=None, airborne_s=None)
    res = _identify(path, "--json")
    assert res.exit_code == 7
    doc = json.loads(res.stdout)
    assert "never armed" in doc["attitude_lag_s"]["pitch"]["reason"]
    assert res.stderr.splitlines()[-1].startswith("error: ")


@pytest.mark.parametrize(
    ("content", "code"), [(b"not a log at all\n", 4), (b"ULog\x01\x12\x35\x01" + bytes(8), 5)]
)
def test_unreadable_files_are_one_error_line(tmp_path, content, code):
    path = tmp_path / "bad.ulg"
    path.write_bytes(content)
    res = _identify(path, "--json")
    assert res.exit_code == code and res.stdout == ""
    assert len(res.stderr.splitlines()) == 1 and res.stderr.startswith("error: ")


def test_a_missing_log_and_a_bad_plot_dir_are_refused(tmp_path):
    res = _identify(tmp_path / "nope.ulg")
    assert res.exit_code == 3 and res.stderr.startswith("error: ")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    res = _identify(EXCITE, "--plot", blocker)
    assert res.exit_code == 2 and "not a directory" in res.stderr
