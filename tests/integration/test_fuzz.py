"""Fuzzing: mutated real logs through analyze and trim, generated configs and formulas.

Seeded and bounded. The log fuzzer runs ``QUADTUNE_FUZZ_CASES`` cases (default 120, about
20 s on 2 busy cores) in one child process under ``RLIMIT_AS`` = 3 GiB and a 20 s alarm per
case; ``QUADTUNE_FUZZ_SEED`` picks another sequence (default fixed, so CI is reproducible).
Every result is held to :func:`helpers.contract.problems`; a failure prints the seed, the case
number and the operators, so it can be replayed. The hypothesis tests run in process with
warnings as errors (derandomized: CI sees the same examples each run). One seeded case per
class of the reliability rules closes the file: unwritable outputs, config numbers beyond
float32 or physics, runs that stop at once, the stderr grammar.
"""

from __future__ import annotations

import os
import random
import time
import warnings
from pathlib import Path

from helpers import contract, mutate
from helpers.cli_child import run_cases
from helpers.flights import write_synthetic_flight
from helpers.timing import hang_guard
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadtune.config import load_config
from quadtune.core.errors import ConfigError

CASES = int(os.environ.get("QUADTUNE_FUZZ_CASES", "120"))
SEED = int(os.environ.get("QUADTUNE_FUZZ_SEED", "20261215"))
#: Logs analyze's and trim's documented failures come from: 0 ok, 2 bad option, 3-7 the log.
LOG_CODES = {0, 2, 3, 4, 5, 6, 7}

BASES = (
    "px4v1.9beta_real_quad_mission_motor_failure_crash.ulg",
    "px4v1.6dev_appended_data_multiple.ulg",
)


def _bases(ulog_samples: Path, tmp: Path) -> dict[str, bytes]:
    syn = write_synthetic_flight(
        tmp / "synthetic.ulg", duration_s=12.0, armed_s=(1, 11), airborne_s=(2, 10)
    )
    out = {"synthetic": syn.read_bytes()}
    out.update({name: (ulog_samples / name).read_bytes() for name in BASES})
    return out


def _log_cases(bases: dict[str, bytes], work: Path, rng: random.Random):
    for i in range(CASES):
        base = rng.choice(sorted(bases))
        data, ops = mutate.mutate(bases[base], rng)
        path = work / f"case{i}.ulg"
        path.write_bytes(data)
        if rng.random() < 0.65:
            argv = ["analyze", str(path), "--json"]
            if i % 40 == 7:
                argv += ["--out", str(work / f"plots{i}")]
        else:
            argv = ["trim", str(path), "--json", "--method", rng.choice(["A", "B"])]
            if argv[-1] == "A":
                argv += ["--config", "thesis_circle"]
        yield argv, f"case {i}: {base} {ops}"


def test_mutated_logs_keep_the_promise(ulog_samples, tmp_path):
    bases = _bases(ulog_samples, tmp_path)
    rng = random.Random(SEED)
    work = tmp_path / "cases"
    work.mkdir()
    cases = list(_log_cases(bases, work, rng))
    before = contract.tree(work)
    t0 = time.perf_counter()
    results = run_cases([a for a, _ in cases], cwd=work, case_s=20.0)
    wall = time.perf_counter() - t0
    bad = []
    for (argv, label), res in zip(cases, results, strict=True):
        found = contract.problems(res, json_out=True)
        if res["exit_code"] not in LOG_CODES:
            found.append(f"exit {res['exit_code']} is not one of analyze's or trim's")
        out_dir = next((argv[i + 1] for i, a in enumerate(argv) if a == "--out"), None)
        if out_dir and res["exit_code"] not in (0, 5) and Path(out_dir).exists():
            found.append("a failed analyze left an output directory")
        if found:
            bad.append(f"seed {SEED} {label} {argv[0]}: {found}")
    after = {k: v for k, v in contract.tree(work).items() if k in before}
    assert after == before, "an input log was changed"
    assert not bad, "\n".join(bad[:10])
    codes = {r["exit_code"] for r in results}
    assert {0, 5} <= codes, f"the mutations should reach both success and damage: {codes}"
    print(f"{CASES} mutated logs in {wall:.1f} s; exit codes {sorted(codes)}")


# --- generated configs -------------------------------------------------------------------------

_NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.sampled_from([0, -1, 1e-320, 5e-324, 1e308, 1e9, "1e9", "1.0e-3", ".5", "nan"]),
)
_LEAF = st.one_of(_NUMBERS, st.text(max_size=8), st.booleans(), st.none())
_VALUE = st.recursive(
    _LEAF,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=12,
)
_SECTIONS = {
    "vehicle": ["mass_kg", "inertia_kg_m2", "arm_length_m", "motor_max_thrust_n"],
    "simulation": ["duration_s", "dt_s", "control_rate_hz", "log_rate_hz", "seed", "model"],
    "trim": ["torque_frd_nm", "hover_thrust"],
    "initial": ["pos_ned_m", "euler_deg", "vel_ned_m_s"],
    "trajectory": ["shape", "expression", "radius_m", "bounds_m"],
    "sensors": ["position", "attitude"],
}
_CONFIG = st.dictionaries(
    st.sampled_from(sorted(_SECTIONS)),
    st.one_of(
        st.dictionaries(st.sampled_from(sum(_SECTIONS.values(), [])), _VALUE, max_size=4),
        _VALUE,
    ),
    max_size=4,
)
_DAMAGE = st.sampled_from(
    [b"", b"\xff\xfe", b"a: &x [*x]\n", b"b: " + b"[" * 200, b"%YAML 1.1\n---\n", b"\t", b"*y"]
)


def _yaml_text(doc: object) -> bytes:
    import io

    from ruamel.yaml import YAML

    out = io.StringIO()
    y = YAML(typ="safe", pure=True)
    y.dump(doc, out)
    return out.getvalue().encode()


@settings(
    max_examples=120,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(doc=_CONFIG, damage=_DAMAGE, where=st.floats(0, 1))
def test_generated_configs_load_or_give_one_config_error(tmp_path, doc, damage, where):
    text = _yaml_text(doc)
    cut = int(len(text) * where)
    path = tmp_path / "generated.yaml"
    path.write_bytes(text[:cut] + damage + text[cut:])
    with warnings.catch_warnings(), hang_guard(10.0):  # milliseconds normally, even for bombs
        warnings.simplefilter("error")
        try:
            load_config(path)
        except ConfigError as exc:
            msg = str(exc)
            assert msg.startswith(str(path)) and "\n" not in msg and len(msg) < 2000, msg


# --- generated formulas ------------------------------------------------------------------------

_ATOM = st.one_of(
    st.sampled_from(["x", "y", "pi", "e", "0", "1", "2", "0.5", "-1", "1e400", "10", "400"]),
    st.floats(allow_nan=False, allow_infinity=False, width=32).map(repr),
)
_FN = st.sampled_from(["sin", "cos", "exp", "log", "sqrt", "abs", "atan", "sinh", "cosh", "tanh"])


def _extend(inner: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    binop = st.tuples(inner, st.sampled_from(["+", "-", "*", "/", "**"]), inner)
    return st.one_of(
        binop.map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
        st.tuples(_FN, inner).map(lambda t: f"{t[0]}({t[1]})"),
        inner.map(lambda a: f"-{a}"),
        st.tuples(inner, inner).map(lambda t: f"hypot({t[0]}, {t[1]})"),
    )


_FORMULA = st.recursive(_ATOM, _extend, max_leaves=8)


@settings(
    max_examples=80,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(body=_FORMULA)
def test_generated_formulas_build_or_give_one_error_naming_them(body):
    from quadtune.core.trajectory import Curve

    formula = f"{body} - 1"
    with warnings.catch_warnings(), hang_guard(30.0):
        warnings.simplefilter("error")
        try:
            Curve(formula, (-3.0, 3.0, -3.0, 3.0))
        except ConfigError as exc:
            msg = str(exc)
            assert formula in msg and "\n" not in msg, msg


# --- generated simulation overrides through the CLI ----------------------------------------------

#: Overrides that once crashed, hung or wrote NaN; each case draws one to three of them.
_RISKY = (
    "simulation.duration_s=1e-9",
    "simulation.duration_s=0.3",
    "simulation.duration_s=1e7",
    "simulation.dt_s=1e-300",
    "initial.euler_deg=[180,0,0]",
    "initial.euler_deg=[89,0,0]",
    "initial.vel_ned_m_s=[1e6,0,0]",
    "vehicle.mass_kg=5e-324",
    "trim.torque_frd_nm=[1e300,0,0]",
    "sensors.position.rate_hz=1e9",
    "simulation.seed=-1",
    "trajectory.shape=expression",
    'trajectory.expression="x**0.5 + y**0.5 - 1"',
    "simulation.bound_m=0.1",
    "gains.k_x=[1e12,1e12,1e12]",
)


def test_generated_simulations_keep_the_promise(tmp_path):
    """Risky overrides drawn with a seed; files change only on success or a divergence."""
    rng = random.Random(SEED)
    cfg = tmp_path / "scenario.yaml"
    cfg.write_text("simulation:\n  duration_s: 0.5\n")
    cases = []
    for i in range(8):
        sets = rng.sample(_RISKY, rng.randint(1, 3))
        if i == 0:
            sets = ["simulation.duration_s=1e-9"]
        argv = ["simulate", str(cfg), "--out", str(tmp_path / f"run{i}"), "--json", "--no-plots"]
        for s in sets + ["simulation.duration_s=0.3"] * (i % 2):
            argv += ["--set", s]
        cases.append(argv)
    before = contract.digests([cfg])
    results = run_cases(cases, cwd=tmp_path, case_s=60.0)
    bad = []
    for i, (argv, res) in enumerate(zip(cases, results, strict=True)):
        found = contract.problems(res, json_out=True)
        out = tmp_path / f"run{i}"
        if res["exit_code"] in (0, 8):
            found += [] if (out / "metrics.json").is_file() else ["no metrics.json"]
            if (out / "metrics.json").is_file():
                contract._no_nan((out / "metrics.json").read_text())
        elif out.exists():
            found.append(f"exit {res['exit_code']} left {sorted(p.name for p in out.iterdir())}")
        if found:
            bad.append(f"{argv}: {found}")
    assert contract.digests([cfg]) == before
    assert not bad, "\n".join(bad)


# --- one seeded case per class of the reliability residue -----------------------------------------

#: Outputs that cannot be made: pseudo file systems, a file where a directory must be, no such
#: parent. Root passes os.access on each; the write itself fails.
_BAD_OUT = ("/proc/quadtune-x", "/proc/self/quadtune-x", "/sys/quadtune-x", "{file}/below")


def test_unwritable_outputs_are_one_error_line_naming_the_path(tmp_path):
    rng = random.Random(SEED)
    log = write_synthetic_flight(tmp_path / "f.ulg", duration_s=8.0, armed_s=(1, 7))
    cfg = tmp_path / "c.yaml"
    cfg.write_text("trim: {hover_thrust: null}\n")
    (tmp_path / "a_file").write_text("x")
    commands = [
        lambda p: ["analyze", str(log), "--out", p],
        lambda p: ["analyze", str(log), "--html", p + ".html"],
        lambda p: ["simulate", "thesis_circle", "--out", p, "--no-plots"],
        lambda p: ["trim", str(log), "--plot", p + ".png"],
        lambda p: ["upload", str(cfg), "--export", p + ".params"],
    ]
    cases, targets = [], []
    for _ in range(10):
        targets.append(rng.choice(_BAD_OUT).format(file=tmp_path / "a_file"))
        cases.append(rng.choice(commands)(targets[-1]))
    before = contract.tree(tmp_path)
    results = run_cases(cases, cwd=tmp_path)
    bad = []
    for argv, target, res in zip(cases, targets, results, strict=True):
        found = contract.problems(res, json_out=False)
        last = (res["stderr"].splitlines() or [""])[-1]
        if res["exit_code"] != 2 or target not in last:
            found.append(f"exit {res['exit_code']}: {last}")
        if found:
            bad.append(f"{argv}: {found}")
    assert contract.tree(tmp_path) == before  # nothing made, nothing half-written
    assert not bad, "\n".join(bad)


#: Config floats that reach the ULog (data, parameters) or a MAVLink parameter.
_REACHES_ULOG = (
    "movement.z_ref_m",
    "movement.v_ref_m_s",
    "trajectory.radius_m",
    "gains.k_f",
    "gains.alpha_z",
    "trim.hover_thrust",
    "trajectory.center_m",
)


def test_config_numbers_beyond_float32_or_physics_name_the_key(tmp_path):
    rng = random.Random(SEED)
    cases, keys = [], []
    for i in range(8):
        key = rng.choice(_REACHES_ULOG)
        value = f"{rng.choice([1, -1]) * rng.uniform(1, 9):.3f}e{rng.randint(39, 308)}"
        if key == "trajectory.radius_m":  # a radius past any flight but inside float32
            value = f"{rng.uniform(2, 9):.2f}e{rng.randint(5, 30)}"
        setting = f"{key}=[{value},0]" if key.endswith("center_m") else f"{key}={value}"
        cases.append(["simulate", "thesis_circle", "--out", str(tmp_path / f"r{i}"), "--json",
                      "--set", setting])  # fmt: skip
        keys.append(key)
    results = run_cases(cases, cwd=tmp_path)
    bad = []
    for argv, key, res in zip(cases, keys, results, strict=True):
        found = contract.problems(res, json_out=True)
        last = (res["stderr"].splitlines() or [""])[-1]
        if res["exit_code"] != 2 or key not in last:
            found.append(f"exit {res['exit_code']}: {last}")
        if found:
            bad.append(f"{argv}: {found}")
    assert not bad, "\n".join(bad)
    assert not any((tmp_path / f"r{i}").exists() for i in range(8))


def test_runs_that_stop_at_once_print_consistent_json(tmp_path):
    """A run that diverges at its first step (or any step): no window ends before it starts."""
    import json

    rng = random.Random(SEED)
    first_step = ["simulation.bound_m=0.01", "initial.vel_ned_m_s=[1e6,0,0]",
                  "initial.euler_deg=[180,0,0]", "initial.vel_ned_m_s=[30,0,0]"]  # fmt: skip
    cases = []
    for i in range(6):
        argv = ["simulate", "thesis_circle", "--out", str(tmp_path / f"d{i}"), "--json"]
        argv += ["--no-plots", "--set", rng.choice(first_step)]
        argv += ["--set", f"simulation.duration_s={rng.choice([0.5, 3.0, 30.0])}"]
        cases.append(argv)
    results = run_cases(cases, cwd=tmp_path)
    bad = []
    for argv, res in zip(cases, results, strict=True):
        found = contract.problems(res, json_out=True)
        m = json.loads(res["stdout"]) if res["stdout"].strip() else {}
        w = m.get("steady_window_s", "absent")
        if res["exit_code"] != 8 or w == "absent":
            found.append(f"exit {res['exit_code']}, window {w}")
        elif w is None:
            ok = m["n_samples"] == 0 and m["rms_xy_m"] is None
            found += [] if ok and m["steady_start_s"] > m["duration_s"] else [f"null window: {m}"]
        elif not (w[0] <= w[1] <= m["duration_planned_s"]):
            found.append(f"impossible window {w}")
        if found:
            bad.append(f"{argv}: {found}")
    assert not bad, "\n".join(bad)


def test_every_stderr_line_follows_the_grammar(tmp_path):
    """note:, warning:, one final error:; each message once; stdout JSON or nothing."""
    rng = random.Random(SEED)
    cfgs = []
    for i, body in enumerate(["trim: {hover_thrust: null}\n", "gains: {k_f: 2.5}\n",
                              "gains: {k_f: -1}\n", "trim: {hover_thrust: 0.95}\n"]):  # fmt: skip
        cfgs.append(tmp_path / f"c{i}.yaml")
        cfgs[-1].write_text(body)
    cases = []
    for i in range(8):
        cfg = rng.choice(cfgs)
        argv = ["upload", str(cfg), "--export", str(tmp_path / f"e{i}.params")]
        cases.append(argv + (["--json"] if rng.random() < 0.5 else []))
    results = run_cases(cases, cwd=tmp_path)
    bad = []
    for argv, res in zip(cases, results, strict=True):
        found = contract.problems(res, json_out="--json" in argv)
        lines = res["stderr"].splitlines()
        if len(set(lines)) != len(lines):
            found.append(f"a line twice: {lines}")
        said = res["stdout"] + "\n".join(lines)
        if said.count("skipped MPC_THR_HOVER") > 1:
            found.append("the skipped note said twice")
        if found:
            bad.append(f"{argv}: {found}")
    assert not bad, "\n".join(bad)
