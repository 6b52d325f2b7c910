"""core/design.py: the noise propagation against a sampled simulation, the lag model's limits."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from quadtune.config import load_config
from quadtune.core import design as D

THESIS = Path(__file__).resolve().parents[2] / "configs" / "thesis_circle.yaml"


@pytest.mark.parametrize(("k", "alpha"), [(3.7, 3.7), (2.06, 2.07), (2.0, 5.0)])
def test_noise_cross_track_matches_the_sampled_loop(k: float, alpha: float) -> None:
    """F'' + (k+a) F' + k a F = -(k a n_p + (k+a) n_v) with n_p, n_v white and held at 50 Hz,
    integrated exactly (zero-order hold) over 4000 s: the sample variance of F (relative error
    ~1 % for this length) within 5 % of the closed form."""
    from scipy.signal import cont2discrete, lfilter, ss2tf

    s = load_config(THESIS, (f"gains.k_f={k}", f"gains.alpha_f={alpha}"))
    ps = s.sensors.position
    a_m = np.array([[0.0, 1.0], [-k * alpha, -(k + alpha)]])
    b_m = np.array([[0.0, 0.0], [-k * alpha, -(k + alpha)]])
    ad, bd, cd, dd, _ = cont2discrete((a_m, b_m, np.eye(2)[:1], np.zeros((1, 2))), 1 / ps.rate_hz)
    rng = np.random.default_rng(3)
    n = int(4000 * ps.rate_hz)
    u = rng.standard_normal((n, 2)) * [ps.pos_noise_std_m, ps.vel_noise_std_m_s]
    y = np.zeros(n)
    for j in (0, 1):  # one transfer function per input, run by lfilter
        num, den = ss2tf(ad, bd, cd, dd, input=j)
        y += lfilter(num[0], den, u[:, j])
    measured = float(np.std(y[2000:]))
    assert measured == pytest.approx(D.noise_cross_track_m(s, s.gains), rel=0.05)


def test_lag_vanishes_without_lag_and_grows_with_the_motor_time_constant() -> None:
    s = load_config(THESIS)
    g = D.gains_from_poles(11.1, 3.7, 2.3)
    ideal = replace(s, vehicle=replace(s.vehicle, motor_time_constant_s=0.0))
    ideal = replace(ideal, simulation=replace(s.simulation, control_rate_hz=1e9))
    v, kap = np.array([1.5]), np.array([2.5])
    delay = D.position_delay_s(s)
    assert D.lag_cross_track_m(ideal, g, v, kap, delay)[0] == pytest.approx(0.0, abs=1e-9)
    e30 = D.lag_cross_track_m(s, g, v, kap, delay)[0]
    slow = replace(s, vehicle=replace(s.vehicle, motor_time_constant_s=0.06))
    assert 0.0 < e30 < D.lag_cross_track_m(slow, g, v, kap, delay)[0]
    # an uncompensated 30 ms position delay costs far more than the motors
    assert D.lag_cross_track_m(s, g, v, kap, 0.0)[0] > 5 * e30


def test_attitude_response_is_one_at_dc_and_pole_limits_name_the_motors() -> None:
    s = load_config(THESIS)
    g = D.gains_from_poles(11.1, 3.7, 2.3)
    assert abs(D.attitude_response(s, g, np.array([0.0]))[0] - 1.0) < 1e-12
    lim = D.pole_limits(s, D.DesignRules())
    assert lim.binding() == ("motors", pytest.approx(1.0 / (3 * 0.03)))
