"""The trim estimators on arrays (quadtune.estimate.trim): signs, scales, CIs, window terms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadtune.core.errors import LogError
from quadtune.core.frames import quat_from_euler, wrap_pi
from quadtune.core.params import Gains, Vehicle
from quadtune.estimate import trim as ct

VEHICLE = Vehicle()
GAINS = Gains()
#: I k alpha of the default (thesis) vehicle and gains: 0.011 * 5 * 5.1 = 0.2805 N m/rad (x, y).
STIFFNESS = np.array([0.011 * 5 * 5.1, 0.011 * 5 * 5.1, 0.021 * 5 * 5.1])


def ar1(n: int, phi: float, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """A stationary AR(1) series: x_k = phi x_(k-1) + e_k, Var x = sigma^2."""
    e = rng.normal(0.0, sigma * math.sqrt(1 - phi * phi), n)
    x = np.empty(n)
    x[0] = rng.normal(0.0, sigma)
    for k in range(1, n):
        x[k] = phi * x[k - 1] + e[k]
    return x


def test_structural_gain_is_inertia_times_k_alpha():
    np.testing.assert_allclose(ct.structural_gain(VEHICLE, GAINS), STIFFNESS, rtol=1e-12)


def test_method_a_sign_follows_design_section_7():
    # A disturbance d = (+0.02, -0.049, 0.01) N m leaves E_ss = d / (I k alpha); delta = -d.
    d = np.array([0.02, -0.049, 0.01])
    e = np.tile(d / STIFFNESS, (200, 1))
    est = ct.estimate_structural(e, VEHICLE, GAINS)
    np.testing.assert_allclose(est.offset_frd_nm.mean, -d, rtol=1e-12)
    assert est.method == "A" and est.offset_norm is None


def test_method_a_adds_the_trim_already_flown():
    d = np.array([0.0, -0.049, 0.0])
    flown = np.array([0.0, 0.03, 0.0])  # part of d already cancelled: E = (d + flown) / (I k a)
    e = np.tile((d + flown) / STIFFNESS, (100, 1))
    est = ct.estimate_structural(e, VEHICLE, GAINS, flown)
    np.testing.assert_allclose(est.offset_frd_nm.mean, -d, atol=1e-15)
    np.testing.assert_allclose(est.correction_frd_nm.mean, -(d + flown), atol=1e-15)


def test_negative_scale_swaps_the_interval_bounds():
    m = ct.mean_ci_columns(np.random.default_rng(0).normal(1.0, 0.1, (50, 3)))
    s = m.scaled([-2.0, 1.0, 3.0])
    assert np.all(s.ci_low < s.mean) and np.all(s.mean < s.ci_high)
    np.testing.assert_allclose(s.ci_low[0], -2.0 * m.ci_high[0])


def test_method_b_scales_with_the_mixer_maximum_torques():
    rng = np.random.default_rng(1)
    sp = np.column_stack([ar1(2000, 0.9, 0.01, rng) + c for c in (0.002, -0.02, 0.0)])
    scale = ct.torque_scale_frd_nm(VEHICLE)
    est = ct.estimate_setpoint(sp, scale)
    np.testing.assert_allclose(est.offset_norm.mean, sp.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(est.offset_frd_nm.mean, sp.mean(axis=0) * scale, rtol=1e-12)
    np.testing.assert_allclose(est.offset_frd_nm.ci_low, est.offset_norm.ci_low * scale)


def test_torque_scale_is_px4s_allocator_normalisation():
    # quad X, l = 0.17 m, T_max = 6 N, lambda = 0.016 m. PX4's pseudo-inverse allocator moves
    # every rotor by 1/sqrt(2) of full thrust for a unit roll or pitch setpoint (2 l T_max) and
    # by the whole of it for a unit yaw setpoint (4 lambda T_max).
    expected = [2 * 0.17 * 6, 2 * 0.17 * 6, 4 * 0.016 * 6]
    np.testing.assert_allclose(ct.torque_scale_frd_nm(VEHICLE), expected, rtol=1e-12)


def test_ci_covers_the_true_mean_of_autocorrelated_samples_about_95_percent():
    # 300 AR(1) series (phi = 0.95, tau about 39 samples): the iid interval covers only
    # about 25 % of them; the autocorrelation-aware one must cover 95 % within binomial noise
    # (sd = sqrt(.95 * .05 / 300) = 1.3 %, so 88 %..99 % is more than 5 sd wide).
    rng = np.random.default_rng(42)
    hits = 0
    for _ in range(300):
        x = ar1(1500, 0.95, 1.0, rng) + 0.3
        m = ct.mean_ci_columns(x)
        hits += bool(m.ci_low[0] <= 0.3 <= m.ci_high[0])
    assert 0.88 <= hits / 300 <= 0.99


def test_hold_is_a_zero_order_hold_with_nan_before_the_first_sample():
    out = ct.hold([1.0, 2.0, 3.0], [10.0, 20.0, 30.0], [0.5, 1.0, 1.5, 2.99, 3.0, 9.0])
    np.testing.assert_array_equal(out[1:], [10.0, 10.0, 20.0, 30.0, 30.0])
    assert math.isnan(out[0])


def test_attitude_error_is_actual_minus_reference_with_yaw_wrapped():
    actual = quat_from_euler([[0.01, -0.02, math.radians(179.0)]])
    ref = quat_from_euler([[0.0, 0.0, math.radians(-179.0)]])
    e = ct.attitude_error_rad(actual, ref)[0]
    np.testing.assert_allclose(e, [0.01, -0.02, math.radians(-2.0)], atol=1e-12)


def test_hover_thrust_is_the_vertical_part_of_the_thrust_setpoint():
    # tilted 10 deg in roll, PX4 commands the collective 0.5 / cos(10 deg) to hold 0.5 vertical
    tilt = math.radians(10.0)
    q = quat_from_euler(np.tile([tilt, 0.0, 0.3], (100, 1)))
    tz = np.full(100, -0.5 / math.cos(tilt))
    h = ct.estimate_hover_thrust(tz, ct.tilt_factor(q))
    assert h.mean[0] == pytest.approx(0.5, rel=1e-12)
    assert ct.estimate_hover_thrust(tz).mean[0] == pytest.approx(0.5 / math.cos(tilt))


def test_window_terms_vanish_for_a_steady_window_and_cancel_a_ramp():
    t = np.linspace(0.0, 10.0, 501)
    ref = np.zeros((t.size, 3))
    steady = np.tile([0.0, -0.17, 0.0], (t.size, 1))
    still = (t, np.zeros((t.size, 3)))
    z = ct.window_terms_frd_nm(t, steady, ref, still, VEHICLE, GAINS, "zero")
    np.testing.assert_allclose(z, 0.0, atol=1e-15)
    # pitch drifting by 0.05 rad over 10 s (mean rate 0.005 rad/s), pitch rate 0.01 -> 0.03 rad/s;
    # both linear, so averaging the ends over END_SPAN_S changes nothing
    drift = steady.copy()
    drift[:, 1] += np.linspace(0.0, 0.05, t.size)
    om = np.zeros((t.size, 3))
    om[:, 1] = np.linspace(0.01, 0.03, t.size)
    w = ct.window_terms_frd_nm(t, drift, ref, (t, om), VEHICLE, GAINS, "zero")
    expected = -0.011 * (5 + 5.1) * 0.005 - 0.011 * 0.02 / 10.0
    assert w[1] == pytest.approx(expected, rel=1e-9)
    # "filtered": the reference's own change counts against it (the law damps E_dot)
    w_f = ct.window_terms_frd_nm(t, drift, drift, (t, om), VEHICLE, GAINS, "filtered")
    assert w_f[1] == pytest.approx(-0.011 * 0.02 / 10.0, rel=1e-9)
    # without body rates the momentum term is left out
    w_n = ct.window_terms_frd_nm(t, drift, ref, None, VEHICLE, GAINS, "zero")
    assert w_n[1] == pytest.approx(-0.011 * (5 + 5.1) * 0.005, rel=1e-9)


def test_mean_rate_averages_the_ends_and_unwraps_angles():
    t = np.linspace(0.0, 4.0, 401)
    yaw = np.radians(179.0) + np.radians(0.5) * t  # crosses +180 deg at t = 2 s
    wrapped = wrap_pi(yaw)[:, None]
    rate = ct.mean_rate(t, wrapped, 0.2, angles=True)
    assert rate[0] == pytest.approx(np.radians(0.5), rel=1e-9)
    # white noise: averaging 0.2 s (21 samples) at each end shrinks the error's sd by
    # sqrt(21) = 4.6; over 300 draws the sd ratio is known to about 4 %, so < 0.35 is safe
    rng = np.random.default_rng(3)
    errs = np.array(
        [
            [ct.mean_rate(t, x, span)[0] - 0.01 for span in (0.0, 0.2)]
            for x in (t * 0.01)[None, :, None] + rng.normal(0.0, 0.01, (300, t.size, 1))
        ]
    )
    assert errs[:, 1].std() < 0.35 * errs[:, 0].std()
    with pytest.raises(LogError, match="longer than"):
        ct.mean_rate(t[:3], wrapped[:3], 1.0)


def test_too_few_or_non_finite_samples_are_refused():
    with pytest.raises(LogError, match="at least 10 samples"):
        ct.mean_ci_columns(np.zeros((5, 3)))
    bad = np.zeros((20, 3))
    bad[3, 1] = np.nan
    with pytest.raises(LogError, match="finite"):
        ct.mean_ci_columns(bad)
    with pytest.raises(LogError, match=r"shape \(N, 3\)"):
        ct.estimate_setpoint(np.zeros((20, 2)), [1.0, 1.0, 1.0])
