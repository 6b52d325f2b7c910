"""`quadtune trim` through the CLI: JSON schema, table, plot, write, and every bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers.samples import BENCH
from helpers.samples import V18 as OLD
from helpers.samples import V115 as TAKEOFF
from helpers.samples import V116 as NEW
from typer.testing import CliRunner

from quadtune.cli import app
from quadtune.config import load_config

runner = CliRunner()


JSON_KEYS = {
    "method",
    "window_s",
    "offset_nm",
    "offset_ci_nm",
    "offset_norm",
    "offset_norm_ci",
    "hover_thrust",
    "hover_thrust_ci",
    "n_samples",
    "candidates",
}


def trim(*args: str):
    return runner.invoke(app, ["trim", *map(str, args)])


def test_json_holds_the_documented_keys(ulog_samples):
    res = trim(ulog_samples / NEW, "--json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc.keys() >= JSON_KEYS
    assert doc["method"] == "B"
    assert doc["offset_nm"] is None  # no config: no mixer to convert with
    assert len(doc["offset_norm"]) == 3 and all(len(ci) == 2 for ci in doc["offset_norm_ci"])
    assert doc["n_samples"] > 1000
    used = [c for c in doc["candidates"] if c["used"]]
    assert len(used) == 1 and used[0]["kept"]
    assert [used[0]["t0_s"], used[0]["t1_s"]] == doc["window_s"]
    assert any(not c["kept"] and "speed above" in c["reason"] for c in doc["candidates"])
    assert "no --config" in res.stderr


def test_config_gives_n_m_and_the_table_shows_everything(ulog_samples, tmp_path):
    cfg = tmp_path / "v.yaml"
    cfg.write_text("vehicle: {arm_length_m: 0.2}\n")
    doc = json.loads(trim(ulog_samples / OLD, "--config", cfg, "--json").stdout)
    assert all(np.isfinite(doc["offset_nm"])) and doc["torque_scale_nm"] is not None
    res = trim(ulog_samples / OLD, "--config", cfg)
    assert res.exit_code == 0, res.output
    for text in ("method B", "offset (N m)", "x (roll)", "z (yaw)", "hover thrust", "used"):
        assert text in res.stdout


def test_window_option_bypasses_detection(ulog_samples):
    doc = json.loads(trim(ulog_samples / NEW, "--window", "20:50", "--json").stdout)
    assert doc["window_s"] == [20.0, 50.0] and doc["window_source"] == "--window"
    assert doc["candidates"][0]["reason"] == "given by --window"
    assert len(doc["candidates"]) > 1  # the detected ones are still reported


def test_hover_threshold_options_reach_the_detector(ulog_samples):
    doc = json.loads(trim(ulog_samples / NEW, "--min-duration", "10", "--json").stdout)
    assert not any(c["kept"] and c["t1_s"] - c["t0_s"] < 10 for c in doc["candidates"])
    res = trim(ulog_samples / NEW, "--min-duration", "40")
    assert res.exit_code == 7 and "no steady hover of 40 s" in res.stderr


def test_plot_is_a_png(ulog_samples, tmp_path):
    png = tmp_path / "w.png"
    res = trim(ulog_samples / NEW, "--plot", png)
    assert res.exit_code == 0, res.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_write_stores_the_estimate_and_reports_old_to_new(ulog_samples, tmp_path):
    cfg = tmp_path / "quad.yaml"
    cfg.write_text("# my quad\nvehicle:\n  mass_kg: 1.1  # with camera\n")
    res = trim(ulog_samples / NEW, "--write", cfg, "--json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    s = load_config(cfg)
    # an axis whose CI holds 0 is not significant: --write keeps the config's value (0) there
    want = [v if ok else 0.0 for v, ok in zip(doc["offset_nm"], doc["significant"], strict=True)]
    assert doc["significant"] == [False, True, True]
    np.testing.assert_allclose(s.trim.torque_frd_nm, want, atol=5e-7)
    assert doc["written"]["kept"] == ["torque_frd_nm[0]"]
    assert s.trim.hover_thrust == pytest.approx(doc["hover_thrust"], abs=5e-5)
    assert "# with camera" in cfg.read_text()
    assert Path(doc["written"]["backup"]).read_text().startswith("# my quad")
    assert "trim.hover_thrust: (unset) ->" in res.stderr
    assert f"next: quadtune simulate {cfg}" in res.stderr and "quadtune upload" in res.stderr


def test_bench_log_is_no_flight(ulog_samples):
    res = trim(ulog_samples / BENCH)
    assert res.exit_code == 7
    assert "never armed" in res.stderr and BENCH in res.stderr
    assert "Traceback" not in res.output


def test_no_hover_names_the_nearest_candidates_and_why(ulog_samples):
    res = trim(ulog_samples / TAKEOFF)
    assert res.exit_code == 7
    err = res.stderr
    assert "no steady hover" in err and "nearest candidates" in err
    assert "17.4-19.4 s" in err and "max speed" in err and "needs 5 s" in err
    assert err.count("\n") == 1  # one line


def test_method_a_without_config_says_so(ulog_samples):
    res = trim(ulog_samples / OLD, "--method", "A")
    assert res.exit_code == 2
    assert "method A needs --config" in res.stderr


def test_missing_torque_setpoint_names_both_topics(trim_hover_log):
    log = trim_hover_log("no_sp.ulg", omit=("vehicle_torque_setpoint",))
    res = trim(log, "--method", "B")
    assert res.exit_code == 6
    assert "'vehicle_torque_setpoint'" in res.stderr and "'actuator_controls_0'" in res.stderr


def test_missing_attitude_setpoint_for_method_a(trim_hover_log, tmp_path):
    log = trim_hover_log("no_att_sp.ulg", omit=("vehicle_attitude_setpoint",))
    cfg = tmp_path / "c.yaml"
    cfg.write_text("{}\n")
    res = trim(log, "--config", cfg, "--method", "A")
    assert res.exit_code == 6
    assert "'vehicle_attitude_setpoint'" in res.stderr


def test_auto_method_with_both_is_b_and_equals_the_synthetic_mean(trim_hover_log):
    doc = json.loads(trim(trim_hover_log(), "--json").stdout)
    assert doc["method"] == "B"
    assert doc["offset_norm"][1] == pytest.approx(0.01, abs=5e-4)  # noise sd 1e-3, n = 900
    assert doc["hover_thrust"] == pytest.approx(0.4, rel=1e-6)


def test_auto_method_without_torque_setpoint_is_a(trim_hover_log, tmp_path):
    log = trim_hover_log("a.ulg", omit=("vehicle_torque_setpoint",))
    cfg = tmp_path / "c.yaml"
    cfg.write_text("{}\n")
    doc = json.loads(trim(log, "--config", cfg, "--json").stdout)
    assert doc["method"] == "A"
    # the reference is 0.01 rad above the actual pitch: E = -0.01, delta = +I k alpha * 0.01
    assert doc["offset_nm"][1] == pytest.approx(0.011 * 5 * 5.1 * 0.01, rel=0.02)
    assert doc["attitude_error_deg"][1] == pytest.approx(-np.degrees(0.01), rel=1e-3)


def test_bad_arguments_are_config_errors(ulog_samples, tmp_path):
    for args, text in (
        (("--window", "50:20"), "expected T0 < T1"),
        (("--window", "abc"), "expected T0:T1"),
        (("--method", "C"), "expected A or B"),
        (("--set", "gains.k_roll=2"), "--set needs --config"),
        (("--compare", ulog_samples / OLD), "needs --plot"),
        (("--max-speed", "-1"), "expected a number >= 0"),
    ):
        res = trim(ulog_samples / NEW, *args)
        assert res.exit_code == 2, (args, res.output)
        assert text in res.stderr, (args, res.stderr)


def test_missing_file_and_not_a_ulog(ulog_samples, tmp_path):
    res = trim(tmp_path / "none.ulg")
    assert res.exit_code == 3 and "no such file" in res.stderr
    res = trim(ulog_samples / "bad_input" / "not_a_ulog.ulg")
    assert res.exit_code == 4 and "not a ULog" in res.stderr


def test_help_names_every_option():
    res = runner.invoke(app, ["trim", "--help"])
    assert res.exit_code == 0
    for opt in ("--config", "--set", "--method", "--window", "--json", "--plot", "--write"):
        assert opt in res.stdout


def test_every_json_key_is_documented(trim_hover_log, tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("{}\n")
    page = Path(__file__).resolve().parents[2] / "docs" / "commands" / "trim.md"
    docs = page.read_text(encoding="utf-8")
    for method in ("A", "B"):
        doc = json.loads(
            trim(trim_hover_log(), "--config", cfg, "--method", method, "--json").stdout
        )
        for key in doc:
            assert f"`{key}`" in docs, key
        for key in doc["candidates"][0]["stats"]:
            assert f"`{key}`" in docs, key


def test_hover_thrust_is_compared_with_px4s_parameter_and_estimate(ulog_samples, tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("{}\n")
    doc = json.loads(trim(ulog_samples / NEW, "--json").stdout)
    # v1.16: MPC_THR_HOVER 0.5 in the parameters, no hover_thrust_estimate topic logged
    assert doc["hover_thrust_param"] == 0.5 and doc["hover_thrust_px4_estimate"] is None
    assert doc["hover_thrust_predicted"] is None  # no config
    res = trim(ulog_samples / NEW, "--config", cfg, "--json")
    # the default vehicle (1 kg, 4 x 6 N) predicts 0.409, far from the 0.222 flown
    assert json.loads(res.stdout)["hover_thrust_predicted"] == pytest.approx(0.4086, abs=1e-4)
    assert "predicts a hover thrust of 0.409" in res.stderr and "0.222" in res.stderr


def test_px4_hover_thrust_estimate_is_the_mean_of_the_valid_ones(ulog_samples):
    # v1.15 SITL logs hover_thrust_estimate, valid from 22.5 s on (0.4897..0.4909 until 24 s);
    # the log has no 5 s hover, so windows are given
    doc = json.loads(trim(ulog_samples / TAKEOFF, "--window", "22:24", "--json").stdout)
    assert doc["hover_thrust_param"] == 0.5
    assert 0.4897 < doc["hover_thrust_px4_estimate"] < 0.4909
    doc = json.loads(trim(ulog_samples / TAKEOFF, "--window", "21:22", "--json").stdout)
    assert doc["hover_thrust_px4_estimate"] is None  # no valid estimate in the window


def test_method_a_on_a_stock_px4_log_warns(ulog_samples, tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("{}\n")
    res = trim(ulog_samples / NEW, "--config", cfg, "--method", "A", "--json")
    assert res.exit_code == 0, res.output
    assert "no TRJ_K_ROLL parameter" in res.stderr and "use --method B" in res.stderr


def test_plot_reports_the_path_written_and_method_b_shows_the_torque(ulog_samples, tmp_path):
    res = trim(ulog_samples / NEW, "--plot", tmp_path / "window", "--json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["plot"] == str(tmp_path / "window.png")
    assert (tmp_path / "window.png").read_bytes()[:4] == b"\x89PNG"
    assert not (tmp_path / "window").exists()


def test_method_b_figure_has_the_torque_setpoint_panel(ulog_samples):
    from quadtune.commands.trim import run_trim
    from quadtune.plots.trim import trim_figure

    r = run_trim(ulog_samples / NEW)
    fig = trim_figure(r)
    assert len(fig.axes) == 4
    lines = fig.axes[3].get_lines()
    means = sorted(ln.get_ydata()[0] for ln in lines if ln.get_linestyle() == "--")
    assert means == pytest.approx(sorted(r.offset_norm.mean), abs=1e-9)


def test_a_bad_plot_path_is_refused_before_the_work(tmp_path):
    res = trim(tmp_path / "missing.ulg", "--plot", tmp_path / "no" / "p.png")
    assert res.exit_code == 2 and "directory" in res.stderr and "does not exist" in res.stderr
