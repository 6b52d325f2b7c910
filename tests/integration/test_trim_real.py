"""Method B on the real PX4 hover logs: finite estimates with CIs, equal to a plain mean.

The plain mean is recomputed here straight from pyulog, independently of quadtune's reader:
the torque setpoint samples whose time ``(timestamp - start) / 1e6`` lies in the reported window
(inclusive), averaged per axis.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers.samples import V18 as OLD
from helpers.samples import V116 as NEW
from pyulog import ULog

from quadtune.commands.trim import run_trim
from quadtune.core.mixer import Mixer
from quadtune.core.params import Vehicle

#: log -> (topic, fields, hover span from the samples README that the window must lie in)
CASES = {
    NEW: ("vehicle_torque_setpoint", ["xyz[0]", "xyz[1]", "xyz[2]"], (19.4, 53.3)),
    OLD: ("actuator_controls_0", ["control[0]", "control[1]", "control[2]"], (20.6, 59.6)),
}


def _plain_mean(path, topic, fields, window):
    ulog = ULog(str(path), [topic])
    d = ulog.get_dataset(topic)
    t = (d.data["timestamp"].astype(np.int64) - ulog.start_timestamp) / 1e6
    sel = (t >= window[0]) & (t <= window[1])
    return np.array([d.data[f][sel].astype(np.float64).mean() for f in fields]), int(sel.sum())


@pytest.mark.parametrize("name", [NEW, OLD])
def test_method_b_equals_the_plain_mean_of_the_torque_setpoint(ulog_samples, name):
    topic, fields, (lo, hi) = CASES[name]
    res = run_trim(ulog_samples / name)
    assert res.method == "B"
    t0, t1 = res.window_s
    assert lo <= t0 < t1 <= hi and t1 - t0 > 25.0  # the long hover, ends trimmed
    mean, n = _plain_mean(ulog_samples / name, topic, fields, res.window_s)
    # same float32 samples summed in float64: only summation order can differ
    np.testing.assert_allclose(res.offset_norm.mean, mean, rtol=1e-9, atol=1e-15)
    assert res.n_samples == n
    ci_lo, ci_hi = res.offset_norm.ci_low, res.offset_norm.ci_high
    assert np.all(np.isfinite(ci_lo)) and np.all(np.isfinite(ci_hi))
    assert np.all(ci_lo < mean) and np.all(mean < ci_hi)
    h = res.hover_thrust
    assert np.isfinite(h.mean[0]) and h.ci_low[0] < h.mean[0] < h.ci_high[0]


def test_new_format_values_match_the_samples_readme(ulog_samples):
    # README: mean torque sp over 19.4-53.3 s about (0.002, -0.022, -0.006), thrust z -0.22
    res = run_trim(ulog_samples / NEW)
    np.testing.assert_allclose(res.offset_norm.mean, [0.002, -0.022, -0.006], atol=1.5e-3)
    # the tilt factor changes the vertical part by under 0.1 % at these angles (< 2 deg)
    assert res.hover_thrust.mean[0] == pytest.approx(0.22, abs=0.005)
    # pitch is the one axis clearly away from zero: its CI excludes 0
    assert res.offset_norm.ci_high[1] < 0.0


def test_old_format_hover_thrust_is_control_3(ulog_samples):
    # README: control[0..2] means about 1e-4, thrust 0.56
    res = run_trim(ulog_samples / OLD)
    assert np.all(np.abs(res.offset_norm.mean) < 1e-3)
    assert res.hover_thrust.mean[0] == pytest.approx(0.56, abs=0.01)


def test_with_a_config_the_offset_is_converted_by_the_mixer(ulog_samples, tmp_path):
    cfg = tmp_path / "vehicle.yaml"
    cfg.write_text("vehicle:\n  arm_length_m: 0.25\n  motor_max_thrust_n: 8.0\n")
    res = run_trim(ulog_samples / NEW, cfg)
    scale = Mixer(Vehicle(arm_length_m=0.25, motor_max_thrust_n=8.0)).torque_scale_frd_nm
    np.testing.assert_allclose(res.offset_frd_nm, res.offset_norm.mean * scale, rtol=1e-12)
    np.testing.assert_allclose(
        res.estimate.offset_frd_nm.ci_high, res.offset_norm.ci_high * scale, rtol=1e-12
    )
