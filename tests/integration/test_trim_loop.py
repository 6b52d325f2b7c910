"""The closed verification loop: simulate -> trim -> simulate with the trim.

1. ``configs/hover_com_offset.yaml`` hovers with the centre of mass 5 mm forward and no trim;
   ``metrics.json`` gives the true disturbance ``d`` (``disturbance_torque_nm``, FRD, N m).
2. ``trim`` on that log must recover ``offset = -d`` within 2 % of ``|d|`` (the required bound;
   measured: about 0.2 %) with a 95 % CI that covers ``-d`` on every axis.
3. The config written by ``trim --write`` is flown again; the mean attitude error over the hover
   must be below 0.05 deg on every axis (the static error before the trim is about 10 deg).

The loop itself runs once, in the ``trim_loop`` fixture (tests/conftest.py).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from quadtune.cli import app

runner = CliRunner()


def test_trim_recovers_the_true_torque_within_2_percent(trim_loop):
    d, first = trim_loop["d"], trim_loop["first"]
    assert np.linalg.norm(d) > 0.04  # 5 mm x 1 kg x g = 0.049 N m about pitch
    assert first["method"] == "A"  # the log carries the structural law's parameters
    offset = np.array(first["offset_nm"])
    assert np.linalg.norm(offset + d) <= 0.02 * np.linalg.norm(d), (offset, -d)


def test_its_confidence_interval_covers_the_true_value(trim_loop):
    d, first = trim_loop["d"], trim_loop["first"]
    for axis, (lo, hi) in enumerate(first["offset_ci_nm"]):
        assert lo <= -d[axis] <= hi, (axis, lo, -d[axis], hi)
    # the untrimmed hover leans by the static error E = d / (I k alpha): about 10 deg in pitch
    assert first["attitude_error_deg"][1] == pytest.approx(
        np.degrees(d[1] / (0.011 * 5 * 5.1)), rel=0.02
    )


def test_flying_with_the_trim_drives_the_static_error_below_0_05_deg(trim_loop):
    second = trim_loop["second"]
    assert second["trim_flown_source"] == "log parameters"
    # --write stored the significant axes (pitch); roll and yaw, whose CI holds 0, kept 0
    first = trim_loop["first"]
    assert first["significant"] == [False, True, False]
    pairs = zip(first["offset_nm"], first["significant"], strict=True)
    want = [v if ok else 0.0 for v, ok in pairs]
    np.testing.assert_allclose(second["trim_flown_nm"], want, atol=1e-6)
    assert np.all(np.abs(second["attitude_error_deg"]) < 0.05), second["attitude_error_deg"]
    # a second round changes the trim by far less than the first estimate's 2 % bound
    d = trim_loop["d"]
    assert np.linalg.norm(np.array(second["correction_nm"])) < 0.01 * np.linalg.norm(d)
    assert trim_loop["png"].read_bytes()[:4] == b"\x89PNG"


def test_method_b_on_the_simulated_log_agrees_with_a(trim_loop):
    # the simulator logs its torque command normalised by PX4's allocator torque scale, so B
    # (mean torque setpoint x that scale) must find the same offset; 2 % as above
    args = ["trim", trim_loop["before_log"], "--config", trim_loop["config"], "--method", "B"]
    res = runner.invoke(app, [*map(str, args), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    d = trim_loop["d"]
    assert np.linalg.norm(np.array(doc["offset_nm"]) + d) <= 0.02 * np.linalg.norm(d)


def test_hover_thrust_is_weight_over_full_thrust(trim_loop):
    # 1 kg, 4 x 6 N: hover thrust m g / (4 T_max) = 0.4086; the CI must cover it (the hover
    # holds its height, so the mean vertical acceleration is zero)
    first = trim_loop["first"]
    expected = 1.0 * 9.80665 / 24.0
    lo, hi = first["hover_thrust_ci"]
    assert lo <= expected <= hi
    assert first["hover_thrust"] == pytest.approx(expected, rel=1e-3)


def test_trim_and_analyze_report_the_attitude_error_with_one_sign(trim_loop):
    """E = actual - reference in both: the CoM 5 mm forward pitches the nose down (E < 0)."""
    first = trim_loop["first"]
    t0, t1 = first["window_s"]
    res = runner.invoke(
        app, ["analyze", str(trim_loop["before_log"]), "--window", f"{t0}:{t1}", "--json"]
    )
    assert res.exit_code == 0, res.output
    (hover,) = json.loads(res.stdout)["hover_segments"]
    pitch_trim = first["attitude_error_deg"][1]
    pitch_analyze = hover["attitude_static_error_deg"][1]
    assert pitch_trim < -5.0  # about -10 deg
    # the same samples up to the setpoint hold (analyze drops setpoints older than 1 s)
    assert pitch_analyze == pytest.approx(pitch_trim, rel=1e-3)
