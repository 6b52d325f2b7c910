"""The law's complementary velocity (core/offboard.VelocityBlend): the position's slope at low
frequency, the estimator's velocity at high frequency."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadtune.core.offboard import VelocityBlend


@settings(max_examples=40, deadline=None)
@given(
    bias=st.floats(-0.3, 0.3),
    speed=st.floats(-2.0, 2.0),
    tau=st.floats(0.1, 2.0),
)
def test_a_constant_velocity_bias_is_removed(bias: float, speed: float, tau: float) -> None:
    """After ten time constants the blend reads the position's slope, not the biased velocity."""
    vb = VelocityBlend(tau)
    dt = 0.01
    out = (0.0, 0.0, 0.0)
    for i in range(int(10 * tau / dt) + 1):
        t = i * dt
        out = vb(t, (speed * t, 0.0, -1.0), (speed + bias, bias, 0.0))
    # the correction converges as exp(-t / tau): 10 tau leaves e^-10 of the bias
    assert out[0] == pytest.approx(speed, abs=1e-4 * (1 + abs(bias)) + 1e-9)
    assert out[1] == pytest.approx(0.0, abs=1e-4)
    assert out[2] == pytest.approx(0.0, abs=1e-12)


def test_fast_velocity_changes_pass_through() -> None:
    """A velocity step shows at once; the position catches up with it afterwards."""
    vb = VelocityBlend(0.5)
    assert vb(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)) == (0.0, 0.0, 0.0)
    out = vb(0.01, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    # the slope over the step is 0, so the correction moves 2 % of the way to -1 m/s
    assert out[0] == pytest.approx(1.0 - 0.01 / 0.51)


def test_zero_time_constant_is_the_estimators_velocity() -> None:
    vb = VelocityBlend(0.0)
    assert vb(0.0, (0.0, 0.0, 0.0), (1.0, 2.0, 3.0)) == (1.0, 2.0, 3.0)
    assert vb(1.0, (5.0, 0.0, 0.0), (1.0, 2.0, 3.0)) == (1.0, 2.0, 3.0)


def test_repeated_samples_do_not_read_as_standing_still() -> None:
    """A sample at the same time again leaves the correction as it is."""
    vb, ref = VelocityBlend(0.5), VelocityBlend(0.5)
    for i in range(50):
        t = 0.02 * i
        p, v = (0.3 * t, 0.0, 0.0), (0.3, 0.0, 0.0)
        out = vb(t, p, v)
        assert vb(t, p, v) == out  # a repeat: no change
        assert ref(t, p, v) == out
    assert math.isclose(out[0], 0.3, abs_tol=1e-9)


def test_reset_forgets_the_correction() -> None:
    vb = VelocityBlend(0.5)
    vb(0.0, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    vb(0.1, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    assert vb.correction_m_s != (0.0, 0.0, 0.0)
    vb.reset()
    assert vb.correction_m_s == (0.0, 0.0, 0.0)
    assert vb(0.2, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)) == (1.0, 0.0, 0.0)
