"""The identification estimators on synthetic signals whose lag, drag and motor lag are known.

Tolerances are chosen from what the noise allows, not from what the code happens to give:

- lag fit: 0.3 deg sensor noise on a 5 deg excitation, 60 s at 100 Hz: T and d within 5 ms,
  and the 95 % interval must hold the truth;
- sine lag: noise-free, so it must match the model's ``(atan(w T) + w d) / w`` to 1 ms;
- step response: a first-order rate loop (tau 30 ms) under white-ish steps: final value within
  10 % of 1 and rise time within 25 % of ``tau ln 9``, the 10-90 % rise of a first-order lag;
- drag: k/m = 0.8 1/s with accelerometer-grade noise: within 5 %, interval holds the truth;
- motor lag: tau 50 ms, both signals low-passed as the command does: within 15 %.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadtune.core.errors import LogError
from quadtune.estimate import drag as D
from quadtune.estimate import lag as L
from quadtune.estimate import step_response as S

DT = 0.01


def _excitation(t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    steps = np.radians(3.0) * np.sign(np.sin(2 * np.pi * 0.3 * t + 0.2))
    return (
        np.radians(5.0) * np.sin(2 * np.pi * 0.5 * t)
        + steps
        + np.radians(0.5) * rng.normal(size=t.size)
    )


def test_lag_fit_recovers_time_constant_and_dead_time_with_an_honest_interval():
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 60.0, DT)
    u = _excitation(t, rng)
    y = L.simulate_lag(u, DT, 0.18, 0.07, 0.0) + 0.003 + rng.normal(0, np.radians(0.3), t.size)
    fit = L.fit_lag([(u[:3000], y[:3000]), (u[3500:], y[3500:])], DT)
    assert fit.time_constant_s == pytest.approx(0.18, abs=0.005)
    assert fit.dead_time_s == pytest.approx(0.07, abs=0.005)
    assert fit.lag_s == pytest.approx(0.25, abs=0.005)
    assert fit.lag_ci_s[0] <= 0.25 <= fit.lag_ci_s[1]
    assert fit.r2 > 0.95 and fit.n_samples == 5500


def test_lag_fit_refuses_too_few_samples():
    with pytest.raises(LogError, match="at least 200 samples"):
        L.fit_lag([(np.zeros(50), np.zeros(50))], DT)


@pytest.mark.parametrize("freq_hz", [0.5, 1.0, 2.0])
def test_sine_lag_matches_the_model_phase(freq_hz):
    t = np.arange(0.0, 20.0, 0.002)
    u = np.radians(5) * np.sin(2 * np.pi * freq_hz * t)
    y = L.simulate_lag(u, 0.002, 0.2, 0.05, 0.0)
    late = t > 5.0  # the start transient gone
    lag, gain = L.sine_time_lag_s(t[late], u[late], y[late], freq_hz)
    assert lag == pytest.approx(L.model_time_lag_s(0.2, 0.05, freq_hz), abs=0.001)
    w = 2 * math.pi * freq_hz
    assert gain == pytest.approx(1 / math.hypot(1, w * 0.2), rel=0.01)


def test_step_response_of_a_first_order_rate_loop():
    rng = np.random.default_rng(0)
    dt = 0.004
    t = np.arange(0.0, 60.0, dt)
    u = 60.0 * np.sign(np.sin(2 * np.pi * 0.7 * t)) + rng.normal(0, 5, t.size)
    y = L.simulate_lag(u, dt, 0.03, 0.0, 0.0) + rng.normal(0, 2, t.size)
    r = S.step_response(u, y, dt)
    assert r.final_value == pytest.approx(1.0, abs=0.1)
    assert r.rise_time_s == pytest.approx(0.03 * math.log(9), rel=0.25)
    assert r.n_frames > 100 and r.response.shape == r.t_s.shape == (125,)


def test_step_response_without_input_says_so():
    u = np.full(5000, 3.0)
    with pytest.raises(LogError, match="no fast manoeuvres"):
        S.step_response(u, u, 0.004)


def test_drag_from_the_horizontal_force_balance():
    rng = np.random.default_rng(1)
    dt, h, c = 0.02, 0.49, 0.8
    t = np.arange(0.0, 80.0, dt)
    v = np.column_stack([2.0 * np.sin(0.3 * t), 1.5 * np.sin(0.21 * t + 1.0)])
    a = D.derivative(v, dt)
    # thrust that makes a = T_h/m - c v: T_z_norm R[0:2, 2] = (a + c v) h / g
    thrust_h = (a + c * v) * h / D.G_M_S2
    a_meas = a + rng.normal(0, 0.05, a.shape)
    fit = D.fit_drag(v, a_meas, thrust_h, h)
    assert fit.drag_per_mass_1_s == pytest.approx(c, rel=0.05)
    assert fit.ci_1_s[0] <= c <= fit.ci_1_s[1]


def test_motor_time_constant_from_commands_and_angular_acceleration():
    from scipy.signal import butter, sosfiltfilt

    rng = np.random.default_rng(2)
    dt, tau = 0.004, 0.05
    t = np.arange(0.0, 40.0, dt)
    cmd = np.column_stack([np.sign(np.sin(2 * np.pi * f * t)) for f in (0.9, 1.3)])
    cmd += 0.2 * rng.normal(size=cmd.shape)
    wdot = np.column_stack([30.0 * L.simulate_lag(cmd[:, j], dt, tau, 0.0, 0.0) for j in range(2)])
    wdot += rng.normal(0, 3.0, wdot.shape)
    sos = butter(2, 5.0, fs=1 / dt, output="sos")
    fit = D.fit_motor_tau(sosfiltfilt(sos, cmd, axis=0), sosfiltfilt(sos, wdot, axis=0), dt)
    assert fit.tau_s == pytest.approx(tau, rel=0.15)


def test_motor_torques_use_px4_quad_x_order():
    # motor 1 front-right up: roll left (negative), pitch up (positive)
    m = np.array([[1.0, 0.0, 0.0, 0.0]])
    assert D.motor_torques(m).tolist() == [[-1.0, 1.0]]
