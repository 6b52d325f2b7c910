"""What ``simulate`` says: overrides, overwrites, divergence, saturation; strict JSON."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from quadtune.cli import app

runner = CliRunner()
SHORT = ["--set", "simulation.duration_s=4", "--no-plots"]


def simulate(*args):
    return runner.invoke(app, ["simulate", *map(str, args)])


def test_overrides_are_listed_and_an_overwrite_is_said(tmp_path):
    first = simulate("thesis_circle", "--out", tmp_path, *SHORT)
    assert first.exit_code == 0, first.output
    assert "overrides (--set): simulation.duration_s=4" in first.stdout
    assert "overwrote" not in first.stdout
    again = simulate("thesis_circle", "--out", tmp_path, *SHORT)
    assert "(overwrote the previous thesis_circle.ulg, metrics.json)" in again.stdout


def test_a_diverged_run_says_what_happened_and_writes_no_nan(tmp_path):
    res = simulate(
        "thesis_circle", "--out", tmp_path, "--no-plots", "--set", "initial.vel_ned_m_s=[30,0,0]"
    )  # leaves the 50 m box at 2.1 s, before the steady window (3.6 s)
    assert res.exit_code == 8
    out = res.stdout
    assert "DIVERGED" in out and "left the bounding box" in out
    assert "never reached (from 3.6 s; the run stopped at 2.12 s)" in out
    assert "nan" not in out.lower() and "RMS cross-track" not in out
    text = (tmp_path / "metrics.json").read_text()
    m = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in metrics.json"))
    # no window whose start is after its end: none at all, and where it would have started
    assert m["steady_window_s"] is None and m["steady_start_s"] == 3.6 > m["duration_s"]
    assert m["rms_xy_m"] is None and m["n_samples"] == 0
    assert m["duration_planned_s"] == 30.0 and m["duration_s"] < 3.0


def test_json_is_strict_and_counts_are_integers(tmp_path):
    res = simulate("thesis_circle", "--out", tmp_path, *SHORT, "--json")
    m = json.loads(res.stdout, parse_constant=lambda c: pytest.fail(c))
    assert isinstance(m["n_samples"], int)
    assert isinstance(m["saturation"]["motors"]["steps"], int)
    # times are whole microseconds, as logged: no float noise such as 3.7600000000000002
    t = m["settle_time_guaranteed_s"]
    assert t == round(t, 6) and len(repr(t)) <= 10


def test_wind_without_drag_is_refused(tmp_path):
    res = simulate(
        "thesis_circle", "--out", tmp_path, "--set", "disturbances.wind.gust_std_m_s=0.5"
    )
    assert res.exit_code == 2
    (line,) = res.stderr.splitlines()
    assert "disturbances.wind.drag_coeff_n_s_m: expected > 0 when the wind is set" in line
    assert not any(tmp_path.iterdir())  # refused before any output


def test_motor_saturation_is_prominent(tmp_path):
    # the tangent-yaw ellipse saturates its motors in the turns: said on stderr, shown in s and %
    res = simulate(
        "ellipse_tangent_yaw", "--out", tmp_path, "--no-plots", "--set", "simulation.duration_s=8"
    )
    assert res.exit_code == 0, res.output
    assert "warning: motors saturated for" in res.stderr
    assert "settle-time guarantee" in res.stderr
    assert "% of" not in res.stdout and "s of 8 s (" in res.stdout


def test_a_simulated_log_says_quadtune_wrote_it(tmp_path):
    simulate("thesis_circle", "--out", tmp_path, *SHORT)
    res = runner.invoke(app, ["analyze", str(tmp_path / "thesis_circle.ulg"), "--json"])
    doc = json.loads(res.stdout)
    assert doc["log"]["px4_version"] is None
    assert doc["log"]["written_by"].startswith("quadtune ")
    text = runner.invoke(app, ["analyze", str(tmp_path / "thesis_circle.ulg")]).stdout
    assert "PX4 0." not in text and "  quadtune " in text
