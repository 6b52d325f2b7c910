"""The stand-in's attitude delay fitted to PX4's identified response (estimate/lag.py)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadtune.estimate.lag import matching_delay_s, model_time_lag_s


@settings(max_examples=40, deadline=None)
@given(tau=st.floats(0.02, 0.5), dead=st.floats(0.0, 0.2))
def test_the_same_time_constant_needs_exactly_the_dead_time(tau: float, dead: float) -> None:
    assert matching_delay_s(tau, dead, tau) == pytest.approx(dead, abs=1e-12)


def test_a_slower_model_needs_less_delay_and_never_a_negative_one() -> None:
    assert matching_delay_s(0.17, 0.087, 0.25) < 0.087
    assert matching_delay_s(0.1, 0.0, 0.5) == 0.0


def test_the_matched_model_has_the_vehicles_lag_within_the_band() -> None:
    """PX4 SIH's identified response (T 0.17 s, d 0.087 s) against the stand-in's 1 / MC_ROLL_P
    = 0.25 s loop: with the fitted delay the sinusoid lags agree within 20 % (the stand-in's
    target) at 0.5, 1 and 2 Hz, the band it is fitted over (+16 %, +5 %, -4 %: the phase's
    least squares weighs the upper end)."""
    delay = matching_delay_s(0.17, 0.087, 0.25)
    for hz in (0.5, 1.0, 2.0):
        px4 = model_time_lag_s(0.17, 0.087, hz)
        standin = model_time_lag_s(0.25, delay, hz)
        assert math.isclose(standin, px4, rel_tol=0.20), (hz, standin, px4)
