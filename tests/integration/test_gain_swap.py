"""Two gains swapped in the config reach the law under their own names, in the compiled loop and
in the Python reference loop alike.

The flight is the thesis circle (rigid body, 3 s of its transient) with the analytic reference
derivatives, so the gains pass through the position law, core.refderiv and the attitude law.

- Gains with different roles (k_f and alpha_v, alpha_z and alpha_v, k_f and k_z, k_roll and
  alpha_pitch): the swapped flight differs from the configured one by far more than the loops
  differ from each other (at least 1e-4 against 1e-9, m, m/s, rad, N, N m), and the compiled
  loop's swapped flight equals the reference loop's swapped flight within 1e-9 (the tolerance
  of tests/integration/test_engine.py: numba's last-bit differences from CPython's math).
- Gains of one error equation (k_f and alpha_f, k_z and alpha_z): the law uses them only as
  k + alpha and k alpha (S' = -alpha S with S = E' + k E gives E'' + (k + alpha) E' + k alpha E),
  and floating-point + and * commute, so each loop flies exactly the configured flight again.
"""

from __future__ import annotations

import numpy as np
import pytest

from quadtune.config import load_config
from quadtune.resources import bundled_dir
from quadtune.sim.reference_loop import simulate_reference
from quadtune.sim.simulate import SimResult, simulate

TOL = 1e-9
CHANGE_MIN = 1e-4
BASE = ["simulation.duration_s=3", "controller.ref_derivatives=analytic"]


def _overrides(a: str, b: str) -> list[str]:
    """The base overrides with gains a and b swapped (their values read from the config)."""
    gains = load_config(bundled_dir() / "thesis_circle.yaml", BASE).gains
    va, vb = getattr(gains, a), getattr(gains, b)
    assert va != vb
    return [*BASE, f"gains.{a}={vb!r}", f"gains.{b}={va!r}"]


def _flights(overrides: list[str]) -> tuple[SimResult, SimResult]:
    s = load_config(bundled_dir() / "thesis_circle.yaml", overrides)
    return simulate(s), simulate_reference(s)


def _max_diff(a: SimResult, b: SimResult) -> float:
    assert a.log.keys() == b.log.keys()
    return max(float(np.max(np.abs(a.log[k] - b.log[k]))) for k in a.log)


@pytest.fixture(scope="module")
def configured() -> tuple[SimResult, SimResult]:
    return _flights(BASE)


@pytest.mark.parametrize(
    ("a", "b"),
    [("k_f", "alpha_v"), ("alpha_z", "alpha_v"), ("k_f", "k_z"), ("k_roll", "alpha_pitch")],
)
def test_swapped_gains_change_the_flight_alike_in_both_loops(
    a: str, b: str, configured: tuple[SimResult, SimResult]
) -> None:
    compiled, reference = _flights(_overrides(a, b))
    for key in compiled.log:
        np.testing.assert_allclose(
            compiled.log[key], reference.log[key], rtol=0, atol=TOL, err_msg=key
        )
    assert compiled.limits == reference.limits
    assert _max_diff(compiled, configured[0]) > CHANGE_MIN
    assert _max_diff(reference, configured[1]) > CHANGE_MIN


@pytest.mark.parametrize(("a", "b"), [("k_f", "alpha_f"), ("k_z", "alpha_z")])
def test_gains_of_one_error_equation_swapped_fly_the_same_flight(
    a: str, b: str, configured: tuple[SimResult, SimResult]
) -> None:
    compiled, reference = _flights(_overrides(a, b))
    for key in compiled.log:
        np.testing.assert_array_equal(compiled.log[key], configured[0].log[key], err_msg=key)
        np.testing.assert_array_equal(reference.log[key], configured[1].log[key], err_msg=key)
