"""Confidence intervals of autocorrelated means: coverage on AR(1) series with known rho."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from quadtune.estimate.stats import integrated_autocorr_time, mean_ci, t_quantile


def ar1(rng: np.random.Generator, n: int, rho: float) -> np.ndarray:
    """Stationary AR(1) with zero mean and unit innovations."""
    e = rng.normal(size=n)
    x = np.empty(n)
    x[0] = e[0] / math.sqrt(1 - rho * rho)
    for i in range(1, n):
        x[i] = rho * x[i - 1] + e[i]
    return x


def _coverage(method: str, rho: float, n: int, seeds: int = 200) -> float:
    hits = 0
    for seed in range(seeds):
        ci = mean_ci(ar1(np.random.default_rng(seed), n, rho), method=method)
        hits += ci.ci_low <= 0.0 <= ci.ci_high
    return hits / seeds


@pytest.mark.parametrize("method", ["iat", "batch"])
def test_ci_covers_the_true_mean_of_ar1_about_95_percent(method):
    # 200 seeds: the coverage estimate has a standard error of sqrt(.95*.05/200) = 1.5 %; the
    # band [0.89, 0.99] allows about 3 sigma below (plus the estimators' known small-sample
    # undercoverage of a point or two) and 2.5 sigma above.
    cov = _coverage(method, rho=0.9, n=2000)
    assert 0.89 <= cov <= 0.99, cov


def test_naive_iid_ci_undercovers_on_ar1():
    # with rho = 0.9 the variance of the mean is (1+rho)/(1-rho) = 19 times the iid one, so
    # the naive interval covers only P(|Z| < 1.96/sqrt(19)) = 35 %
    cov = _coverage("iid", rho=0.9, n=2000)
    assert cov < 0.6, cov


def test_iat_matches_ar1_theory():
    # tau = (1+rho)/(1-rho) = 9 for rho = 0.8; at n = 200 000 the estimate's relative error
    # is about sqrt(2 (2M+1) / n) with window M ~ 5 tau, i.e. a few percent: allow 10 %
    x = ar1(np.random.default_rng(7), 200_000, 0.8)
    assert integrated_autocorr_time(x) == pytest.approx(9.0, rel=0.10)


def test_white_noise_has_n_eff_near_n():
    ci = mean_ci(np.random.default_rng(3).normal(size=5000))
    # tau of white noise is 1; the initial positive sequence adds a little noise: 15 %
    assert ci.n_eff == pytest.approx(5000, rel=0.15)
    assert ci.n == 5000


def test_student_t_quantiles():
    # reference values from standard tables, given to 3 decimals: hence abs=1e-3
    table = [(1, 12.706), (2, 4.303), (3, 3.182), (5, 2.571), (10, 2.228), (29, 2.045),
             (30, 2.042), (120, 1.980)]  # fmt: skip
    for nu, want in table:
        assert t_quantile(0.975, nu) == pytest.approx(want, abs=1e-3)
        assert t_quantile(0.025, nu) == pytest.approx(-want, abs=1e-3)


def test_edge_cases():
    assert math.isnan(mean_ci([]).mean)
    one = mean_ci([2.0])
    assert one.mean == 2.0 and math.isnan(one.ci_low)
    const = mean_ci(np.full(50, 1.5))
    assert (const.ci_low, const.mean, const.ci_high) == (1.5, 1.5, 1.5)
    nan = mean_ci([1.0, np.nan, 3.0, np.inf])
    assert nan.n == 2 and nan.mean == 2.0
    with pytest.raises(ValueError):
        mean_ci([1.0, 2.0], method="bootstrap")


def test_scaled_keeps_the_interval_relative():
    ci = mean_ci(np.random.default_rng(0).normal(1.0, 0.1, 300))
    d = ci.scaled(180 / math.pi)
    assert d.mean == pytest.approx(ci.mean * 180 / math.pi)
    assert d.half_width == pytest.approx(ci.half_width * 180 / math.pi)
    assert d.n_eff == ci.n_eff


@settings(max_examples=200, deadline=None)
@given(
    hnp.arrays(
        np.float64, st.integers(2, 300), elements=st.floats(-1e6, 1e6, allow_subnormal=False)
    ),
    st.sampled_from(["iat", "batch", "iid"]),
)
def test_interval_always_brackets_the_mean(x, method):
    ci = mean_ci(x, method=method)
    assert ci.n == x.size
    assert 0 < ci.n_eff <= ci.n
    if not math.isnan(ci.ci_low):
        # float rounding on a constant-ish series: allow one ulp of the magnitude
        slack = 1e-9 * max(1.0, abs(ci.mean))
        assert ci.ci_low - slack <= ci.mean <= ci.ci_high + slack
