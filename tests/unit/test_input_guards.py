"""The input guards of the config loader, the expression compiler and the run estimate.

Each case is one class of bad input that once escaped as a Python exception, hung or printed
a warning. Warnings are errors here (``simplefilter("error")``): a guard that only hides a
RuntimeWarning behind the exception fails the test.
"""

from __future__ import annotations

import os
import warnings

import pytest
from helpers.timing import hang_guard

from quadtune.config import MAX_YAML_DEPTH, MAX_YAML_VALUES, build_scenario, load_config
from quadtune.core.errors import ConfigError
from quadtune.core.trajectory import Curve
from quadtune.sim.simulate import MAX_RUN_MEMORY_BYTES, MAX_RUN_WALL_S, estimate_run


@pytest.fixture(autouse=True)
def _warnings_are_errors():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


def _load(tmp_path, data: bytes, overrides=()):
    p = tmp_path / "c.yaml"
    p.write_bytes(data)
    return load_config(p, overrides)


def _refused(tmp_path, data: bytes, *words: str) -> str:
    with pytest.raises(ConfigError) as exc:
        _load(tmp_path, data)
    msg = str(exc.value)
    assert msg.startswith(str(tmp_path / "c.yaml")), msg
    for w in words:
        assert w in msg, msg
    return msg


def test_non_utf8_names_the_byte_and_line(tmp_path):
    _refused(tmp_path, b"simulation:\n  duration_s: 1\n# \xff\n", "not UTF-8", "0xff", "line 3")


def test_byte_order_mark_is_accepted(tmp_path):
    assert _load(tmp_path, b"\xef\xbb\xbfsimulation: {duration_s: 2}\n").simulation.duration_s == 2


def test_deep_nesting_is_refused_at_the_depth_limit(tmp_path):
    _refused(tmp_path, b"a: " + b"[" * 1000 + b"]" * 1000 + b"\n", f"deeper than {MAX_YAML_DEPTH}")
    block = "".join(f"{' ' * i}k{i}:\n" for i in range(300)).encode()
    _refused(tmp_path, block, f"deeper than {MAX_YAML_DEPTH}")


def test_recursive_anchor_is_refused(tmp_path):
    _refused(tmp_path, b"simulation: &r {duration_s: *r}\n", "refers to itself")
    _refused(tmp_path, b"a: &r [*r]\n", "refers to itself")


def test_alias_bomb_is_refused_quickly(tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 10)]
    with hang_guard(5.0):  # 9**10 values expanded would take hours
        msg = _refused(tmp_path, ("\n".join(lines) + "\n").encode(), f"more than {MAX_YAML_VALUES}")
    assert len(msg) < 300


def test_huge_integers(tmp_path):
    _refused(tmp_path, b"simulation: {duration_s: " + b"9" * 400 + b"}\n", "401 digits", "finite")
    _refused(tmp_path, b"simulation: {duration_s: " + b"9" * 5000 + b"}\n", "cannot be read")
    _refused(tmp_path, b"simulation: {seed: " + b"9" * 40 + b"}\n", "simulation.seed")


def test_yaml11_exponent_is_the_number_meant(tmp_path):
    s = _load(tmp_path, b"%YAML 1.1\n---\nsimulation: {duration_s: 1e1, dt_s: 1.0e-3}\n")
    assert s.simulation.duration_s == 10.0 and s.simulation.dt_s == 1e-3
    assert build_scenario({"simulation": {"duration_s": "2.5e0"}}).simulation.duration_s == 2.5
    with pytest.raises(ConfigError, match="expected a number"):
        build_scenario({"simulation": {"duration_s": "ten"}})


def test_fifo_and_directory_are_refused_without_blocking(tmp_path):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="not a regular file \\(a FIFO\\)"):
        load_config(fifo)
    with pytest.raises(ConfigError, match="not a regular file \\(a directory\\)"):
        load_config(tmp_path)


def test_oversized_file_is_refused(tmp_path):
    _refused(tmp_path, b"#" * (1 << 20) + b"\n", "limit is 1048576 bytes")


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("trim.torque_frd_nm=[1e300,0,0]", "trim.torque_frd_nm"),
        ("vehicle.mass_kg=5e-324", "vehicle.mass_kg"),
        ("simulation.seed=-1", "simulation.seed"),
        ("vehicle.inertia_kg_m2=[1e-320,0.01,0.01]", "vehicle.inertia_kg_m2"),
    ],
)
def test_values_a_run_cannot_survive_are_refused(tmp_path, override, key):
    with pytest.raises(ConfigError, match=key.replace(".", "\\.")):
        _load(tmp_path, b"{}\n", [override])


def test_run_estimate_refuses_what_would_not_fit():
    big = build_scenario({"simulation": {"duration_s": 1e6}})
    est = estimate_run(big)
    assert est.memory_bytes > MAX_RUN_MEMORY_BYTES and "GiB" in (est.over_limits() or "")
    noisy = {"rate_hz": 1e9, "pos_noise_std_m": 0.01}
    rate = build_scenario({"sensors": {"position": noisy}})
    assert estimate_run(rate).over_limits() is None  # one sample per step at most: 30k samples
    long = build_scenario({"simulation": {"duration_s": 1e4, "dt_s": 1e-5, "log_rate_hz": 1.0}})
    assert estimate_run(long).wall_s > MAX_RUN_WALL_S
    assert "s of computing" in (estimate_run(long).over_limits() or "")
    assert estimate_run(build_scenario({})).over_limits() is None


# --- expressions ------------------------------------------------------------------------------

BOUNDS = (-3.0, 3.0, -3.0, 3.0)


@pytest.mark.parametrize(
    ("formula", "says"),
    [
        ("x**9**9**9", "overflows"),
        ("10**400+x", "(10 ** 400) overflows"),
        ("exp(1000)+x", "exp(1000) overflows"),
        ("log(-1)", "log(-1) is not a finite real number"),
        ("sqrt(-1)", "sqrt(-1) is not a finite real number"),
        ("(-1)**1e400+x", "overflows"),
        ("1/0 + x", "divides by zero"),
        ("1" + "0" * 400 + "*x - 1", "overflows"),
    ],
)
def test_constant_parts_that_have_no_value(formula, says):
    with hang_guard(2.0), pytest.raises(ConfigError) as exc:
        Curve(formula, BOUNDS)
    msg = str(exc.value)
    assert msg.startswith("trajectory.expression: ") and repr(formula) in msg and says in msg


@pytest.mark.parametrize(
    "formula",
    ["x**0.5 + y**0.5 - 1", "1/(x-x)", "x**-1 - 1", "log(x) + log(y) - 1", "exp(1000*x) - 2"],
)
def test_formulas_off_their_domain_give_one_error_or_a_curve(formula):
    """Complex values, 1/0 and overflow at run time: a TrajectoryError naming f, or a curve."""
    try:
        curve = Curve(formula, BOUNDS)
    except ConfigError as exc:
        assert f"f = {formula}" in str(exc)
    else:
        assert curve.length_m > 0


def test_scalar_evaluation_is_real_and_never_raises():
    """The math tape (the controller's) gives IEEE values where Python would raise or go complex."""
    import math

    from quadtune.core import expr

    node = expr.parse("sqrt(x) + y**0.5 + 1/x + log(x) + x**-1 + sinh(y)")
    run = expr.compile_tape((node, expr.diff(node, "x")))
    f, fx = run(-1.0, -1.0)
    assert isinstance(f, float) and math.isnan(f) and isinstance(fx, float)
    f, _ = run(0.0, 1000.0)  # 1/0, log(0), 0**-1, sinh overflow
    assert isinstance(f, float) and not math.isfinite(f)
    assert run(1.0, 4.0)[0] == pytest.approx(1 + 2 + 1 + 0 + 1 + math.sinh(4.0))
