"""The path loop through PX4 (core/offboard_loop.py): closed-loop roots, margins, and the
estimate's floor against a time-domain simulation of the same loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadtune.core import offboard_loop as OL

SIH = OL.InnerLoop(time_constant_s=0.17, dead_time_s=0.097)
FLY = OL.Compensation(lead_s=0.2, lead_filter_s=0.05, lag_s=0.15, ki_f=0.5, velocity_blend_s=0.5)
EKF2 = OL.EstimatorError(pos_std_m=0.055, pos_tau_s=2.0, vel_std_m_s=0.115, vel_tau_s=0.5)


@settings(max_examples=30, deadline=None)
@given(p=st.floats(0.2, 20.0))
def test_an_ideal_inner_loop_is_stable_at_every_pole(p: float) -> None:
    """No lag, no dead time: s^2 + 2 p s + p^2, the law's own double pole."""
    ideal = OL.InnerLoop(1e-5, 0.0)
    poles = OL.closed_loop_poles(p, ideal, OL.Compensation())
    assert np.all(poles.real < 0)
    # the two slow roots are the double pole at -p (the 10 us lag adds one far away and
    # splits the double root by about sqrt(p^3 T))
    slow = poles[np.argsort(-poles.real)][:2]
    assert slow.real == pytest.approx([-p, -p], rel=0.03)


def test_the_phase_margin_of_the_double_integrator_with_pd() -> None:
    """L = (p^2 + 2 p s) / s^2 crosses |L| = 1 at w^2 = p^2 (2 + sqrt(5)) with the phase
    margin atan(2 w / p), the PD zero's phase there (a 1 ms lag takes 0.3 deg of it)."""
    p = 2.0
    ideal = OL.InnerLoop(1e-3, 0.0)
    m = OL.margins(p, ideal, OL.Compensation())
    # |p^2 + 2 j p w| = w^2  ->  w^4 - 4 p^2 w^2 - p^4 = 0
    w = p * math.sqrt(2 + math.sqrt(5))
    assert m.crossover_hz == pytest.approx(w / (2 * math.pi), rel=2e-3)
    assert m.phase_margin_deg == pytest.approx(math.degrees(math.atan2(2 * w, p)), abs=0.5)


def test_dead_time_costs_its_phase_at_crossover() -> None:
    """Adding a dead time d removes w_c d of phase margin at an unchanged crossover."""
    p, d = 2.0, 0.05
    base = OL.margins(p, OL.InnerLoop(1e-3, 0.0), OL.Compensation())
    late = OL.margins(p, OL.InnerLoop(1e-3, d), OL.Compensation())
    wc = 2 * math.pi * base.crossover_hz
    lost_deg = math.degrees(wc * d)
    assert late.phase_margin_deg == pytest.approx(base.phase_margin_deg - lost_deg, abs=0.3)


def test_the_roots_and_the_frequency_response_agree_on_stability() -> None:
    """Raising the pole through PX4's loop: stable with a positive margin, then unstable, at
    the same pole by the Pade roots and by the phase margin crossing zero."""
    ps = np.linspace(1.0, 6.0, 51)
    ms = [OL.margins(float(p), SIH, FLY) for p in ps]
    first_unstable = next(i for i, m in enumerate(ms) if not m.stable)
    assert 0 < first_unstable < len(ps) - 1
    assert all(m.stable for m in ms[:first_unstable])
    assert ms[first_unstable - 1].phase_margin_deg < 5.0  # it was about to go
    assert not any(m.stable for m in ms[first_unstable:])


def test_the_lead_buys_phase_margin() -> None:
    no_lead = OL.Compensation(lag_s=0.26, ki_f=0.5)
    assert OL.fastest_pole(SIH, FLY, 30.0, 20.0) > 1.3 * OL.fastest_pole(SIH, no_lead, 30.0, 20.0)


def test_fastest_pole_keeps_the_margin_and_the_next_step_does_not() -> None:
    p = OL.fastest_pole(SIH, FLY, 30.0, 20.0)
    assert OL.margins(p, SIH, FLY).phase_margin_deg >= 30.0
    assert OL.margins(p / 0.99, SIH, FLY).phase_margin_deg < 30.0


def test_the_blend_lowers_the_floor_of_an_inconsistent_velocity() -> None:
    """The estimator's velocity error, independent of its position's, through the damping:
    flying the position's slope below 0.3 Hz removes most of it."""
    raw = OL.Compensation(lead_s=0.2, lag_s=0.15, ki_f=0.5)
    assert OL.estimate_floor_m(2.5, SIH, FLY, EKF2) < 0.7 * OL.estimate_floor_m(2.5, SIH, raw, EKF2)
    assert OL.estimate_floor_m(2.5, SIH, FLY, OL.EstimatorError(0, 1, 0, 1)) == 0.0
    assert OL.estimate_floor_m(20.0, SIH, FLY, EKF2) == math.inf  # unstable


def _simulate_rms(p: float, seconds: float, seed: int) -> tuple[float, float]:
    """The same linear loop in the time domain (5 ms steps, seeded Gauss-Markov errors): the
    RMS of the estimate's cross-track error and of the true one."""
    dt = 0.005
    n = int(seconds / dt)
    rng = np.random.default_rng(seed)
    inner, c, e = SIH, FLY, EKF2
    a_p, a_v = math.exp(-dt / e.pos_tau_s), math.exp(-dt / e.vel_tau_s)
    q_p = e.pos_std_m * math.sqrt(1 - a_p * a_p)
    q_v = e.vel_std_m_s * math.sqrt(1 - a_v * a_v)
    delay = int(round(inner.dead_time_s / dt))
    sent = [0.0] * (delay + 1)
    x = v = acc = w_p = w_v = integ = corr = rate = 0.0
    prev_xhat = prev_cmd = 0.0
    sq = sq_true = 0.0
    for i in range(n):
        w_p = a_p * w_p + q_p * rng.standard_normal()
        w_v = a_v * w_v + q_v * rng.standard_normal()
        x_hat, v_hat = x + w_p, v + w_v
        if i:
            k_b = dt / (c.velocity_blend_s + dt)
            corr += k_b * ((x_hat - prev_xhat) / dt - v_hat - corr)
        prev_xhat = x_hat
        v_law = v_hat + corr
        f_p = x_hat + c.lag_s * v_law
        integ += f_p * dt
        cmd = -(p * p * f_p + c.ki_f * integ + 2 * p * v_law)
        if i:
            k_l = dt / (c.lead_filter_s + dt)
            rate += k_l * ((cmd - prev_cmd) / dt - rate)
        prev_cmd = cmd
        sent.append(cmd + c.lead_s * rate)
        acc += dt / inner.time_constant_s * (sent.pop(0) - acc)
        v += acc * dt
        x += v * dt
        if i * dt > 20.0:
            sq += x_hat * x_hat
            sq_true += x * x
    kept = n - int(20.0 / dt) - 1
    return math.sqrt(sq / kept), math.sqrt(sq_true / kept)


@pytest.mark.slow
def test_the_floor_matches_a_time_domain_simulation_of_the_loop() -> None:
    """Cross-model check: the frequency-domain floor against 1500 s of the same loop simulated
    step by step; tolerance 10 % (the simulated RMS of a 2 s-correlated error over 1500 s has
    about 5 % standard error, plus the 5 ms discretisation of the dead time and filters)."""
    p = 2.5
    sim_est, sim_true = _simulate_rms(p, 1500.0, seed=7)
    assert sim_est == pytest.approx(OL.estimate_floor_m(p, SIH, FLY, EKF2), rel=0.10)
    assert sim_true == pytest.approx(OL.truth_floor_m(p, SIH, FLY, EKF2), rel=0.10)
