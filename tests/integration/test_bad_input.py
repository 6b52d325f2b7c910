"""One explicit test per class of bad input, including what the fuzzer cannot reach.

Logs are damaged copies of a real PX4 log (tests/helpers/ulog_bytes.py); file-system cases
(FIFOs, directories, links, permissions) are made here. Permission cases run the real
``quadtune`` as the unprivileged user ``nobody`` via ``setpriv``, since root's override would
let every write through.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import tempfile
import time
from pathlib import Path

import pytest
from helpers import contract
from helpers import ulog_bytes as ub
from helpers.other_user import run_as_nobody, skip_unless_nobody_can_run
from typer.testing import CliRunner

from quadtune.cli import app

V116 = "px4v1.16_real_quad_offboard_hover_gps_interference.ulg"
runner = CliRunner()


def _run(*argv: str) -> dict:
    t0 = time.perf_counter()
    res = runner.invoke(app, list(argv), catch_exceptions=False)
    return {
        "exit_code": res.exit_code,
        "stdout": res.stdout,
        "stderr": res.stderr,
        "traceback": None,
        "wall_s": time.perf_counter() - t0,
        "argv": list(argv),
    }


def _ok(res: dict, code: int) -> list[str]:
    """The stderr lines, after checking the promise and the exit code."""
    assert contract.problems(res, json_out="--json" in res["argv"]) == []
    assert res["exit_code"] == code, res["stderr"]
    return res["stderr"].splitlines()


@pytest.fixture(scope="module")
def v116(ulog_samples) -> bytes:
    return (ulog_samples / V116).read_bytes()


def _write(tmp_path: Path, name: str, data: bytes) -> Path:
    p = tmp_path / name
    p.write_bytes(data)
    return p


# --- logs ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("start_us", [2**63, 2**63 + 10**12, 10**18])
def test_start_timestamp_beyond_int64_or_after_the_data(tmp_path, v116, start_us):
    log = _write(tmp_path, "start.ulg", ub.with_start_timestamp(v116, start_us))
    res = _run("analyze", str(log), "--json")
    lines = _ok(res, 0)
    assert any("start timestamp" in ln and "after the data" in ln for ln in lines)
    doc = json.loads(res["stdout"])
    assert 60.0 < doc["log"]["duration_s"] < 63.0


def test_nested_array_formats_are_bounded(tmp_path, v116):
    """Four levels of 65535-element arrays: 1.8e19 fields for pyulog; refused in milliseconds."""
    log = _write(tmp_path, "bomb.ulg", ub.nested_array_bomb(v116, levels=4))
    res = _run("analyze", str(log), "--json")
    lines = _ok(res, 5)
    assert any("damaged format definition" in ln and "'bomb'" in ln for ln in lines)
    loop = _write(tmp_path, "loop.ulg", ub.self_containing(v116))
    lines = _ok(_run("trim", str(loop), "--json"), 0)
    assert any("contains itself" in ln for ln in lines)


def test_garbage_quaternions_and_thrust_are_dropped_with_a_warning(tmp_path, v116):
    data = v116
    for i in range(4):
        data = ub.set_field(data, "vehicle_attitude", f"q[{i}]", 3e30, every=3)
    data = ub.set_field(data, "vehicle_thrust_setpoint", "xyz[2]", -2.25e30, every=2)
    log = _write(tmp_path, "garbage.ulg", data)
    res = _run("trim", str(log), "--json", "--method", "B", "--window", "20:50")
    lines = _ok(res, 0)
    assert any("q_att: dropped" in ln and "impossible" in ln for ln in lines)
    assert any("thrust_sp_norm: dropped" in ln for ln in lines)
    doc = json.loads(res["stdout"])
    assert 0.0 < doc["hover_thrust"] < 1.0


def test_windows_beyond_any_log(ulog_samples):
    log = str(ulog_samples / V116)
    for cmd in ("analyze", "trim"):
        for window in ("0:1e308", "0:1e20", "-1e300:5"):
            lines = _ok(_run(cmd, log, "--window", window, "--json"), 2)
            assert "--window" in lines[-1] and "within" in lines[-1]
    res = _run("trim", log, "--window", "20:1e9", "--json", "--method", "B")
    _ok(res, 0)
    assert json.loads(res["stdout"])["duration_s"] < 63.0  # the data's part of the window


def test_analyze_damaged_log_ends_with_an_error_line(ulog_samples):
    res = _run("analyze", str(ulog_samples / "bad_input" / "truncated_mid_message.ulg"), "--json")
    lines = _ok(res, 5)
    assert lines[-1].startswith("error: ") and "truncated" in lines[-1]
    json.loads(res["stdout"])  # the valid part's results are still printed


def test_injected_garbage_leaks_no_python_warning(ulog_samples):
    res = _run("analyze", str(ulog_samples / "bad_input" / "garbage_bytes_injected.ulg"), "--json")
    assert not [ln for ln in res["stderr"].splitlines() if ln.startswith("warning: internal")]
    _ok(res, 5)


def test_pyulog_failures_are_described_in_words():
    from quadtune.ulog.reader import _describe

    for exc in (RecursionError(), OSError(22, "Invalid argument"), KeyError("x"), MemoryError()):
        text = _describe(exc)
        assert "Error" not in text and "Errno" not in text and len(text) > 10


# --- simulate -------------------------------------------------------------------------------------


def test_first_step_divergence_keeps_a_partial_log(tmp_path):
    out = tmp_path / "flip"
    res = _run(
        "simulate",
        "thesis_circle",
        "--out",
        str(out),
        "--json",
        "--no-plots",
        "--set",
        "initial.euler_deg=[180,0,0]",
    )
    lines = _ok(res, 8)
    assert "flipped" in lines[-1] and "t=0.000 s" in lines[-1]
    assert (out / "thesis_circle.ulg").stat().st_size > 0 and (out / "metrics.json").is_file()


def test_tiny_duration_gives_null_not_nan(tmp_path):
    out = tmp_path / "tiny"
    res = _run(
        "simulate",
        "thesis_circle",
        "--out",
        str(out),
        "--json",
        "--no-plots",
        "--set",
        "simulation.duration_s=1e-9",
    )
    _ok(res, 0)
    doc = contract._no_nan(res["stdout"])
    assert doc["rms_xy_m"] is None
    contract._no_nan((out / "metrics.json").read_text())


def test_run_beyond_the_limits_is_refused_before_it_starts(tmp_path, monkeypatch):
    out = tmp_path / "big"
    lines = _ok(
        _run("simulate", "thesis_circle", "--out", str(out), "--set", "simulation.duration_s=1e6"),
        2,
    )
    assert "GiB of memory" in lines[-1] and "--no-limits" in lines[-1]
    assert not out.exists()
    import quadtune.sim.simulate as sim_simulate

    monkeypatch.setattr(sim_simulate, "MAX_RUN_WALL_S", 1e-3)  # a 0.3 s run is now "too long"
    sets = ("--set", "simulation.duration_s=0.3", "--json", "--no-plots")
    lines = _ok(_run("simulate", "thesis_circle", "--out", str(out), *sets), 2)
    assert "s of computing" in lines[-1] and not out.exists()
    _ok(_run("simulate", "thesis_circle", "--out", str(out), "--no-limits", *sets), 0)


# --- the file system ------------------------------------------------------------------------------


def test_fifos_and_directories_are_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    for argv in (
        ["analyze", str(fifo)],
        ["trim", str(fifo)],
        ["simulate", str(fifo)],
        ["analyze", str(tmp_path)],
        ["simulate", str(tmp_path)],
    ):
        res = _run(*argv)
        assert res["exit_code"] in (2, 3), res
        assert contract.problems(res, json_out=False) == []


def test_links_are_read_through(tmp_path, ulog_samples, v116):
    sym = tmp_path / "sym.ulg"
    sym.symlink_to(ulog_samples / V116)
    hard = _write(tmp_path, "real.ulg", v116)
    os.link(hard, tmp_path / "hard.ulg")
    for log in (sym, tmp_path / "hard.ulg"):
        _ok(_run("trim", str(log), "--json", "--method", "B"), 0)
    cfg = tmp_path / "real.yaml"
    cfg.write_text("simulation: {duration_s: 0.2}\n")
    (tmp_path / "link.yaml").symlink_to(cfg)
    _ok(
        _run(
            "simulate",
            str(tmp_path / "link.yaml"),
            "--out",
            str(tmp_path / "o"),
            "--json",
            "--no-plots",
        ),
        0,
    )
    dangling = tmp_path / "dangling.yaml"
    dangling.symlink_to(tmp_path / "missing.yaml")
    lines = _ok(_run("simulate", str(dangling), "--json"), 2)
    assert "not found" in lines[-1]


def _as_nobody(*argv: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {"PATH": os.environ.get("PATH", ""), "HOME": str(cwd), "NUMBA_CACHE_DIR": str(cwd)}
    return run_as_nobody(list(argv), cwd=cwd, env=env)


def test_permissions_without_roots_override(ulog_samples):
    skip_unless_nobody_can_run()
    root = Path(tempfile.mkdtemp(prefix="quadtune-perm-"))
    try:
        root.chmod(0o777)
        ro = root / "readonly"
        ro.mkdir()
        shutil.copy(ulog_samples / V116, ro / "flight.ulg")
        secret = root / "secret.ulg"
        shutil.copy(ulog_samples / V116, secret)
        secret.chmod(0o000)
        ro.chmod(0o555)
        (ro / "flight.ulg").chmod(0o444)
        before = contract.tree(ro)
        cases = [
            (["analyze", str(ro / "flight.ulg"), "--out", str(ro / "plots")], "--out"),
            (["analyze", str(ro / "flight.ulg"), "--html", str(ro / "r.html")], "--html"),
            (["trim", str(ro / "flight.ulg"), "--plot", str(ro / "t.png")], "plot"),
            (["simulate", "thesis_circle", "--out", str(ro / "sim")], "output directory"),
            (["analyze", str(secret)], "permission denied"),
        ]
        for argv, says in cases:
            proc = _as_nobody(*argv, cwd=root)
            lines = proc.stderr.splitlines()
            assert proc.returncode in (2, 3), (argv, proc.stderr[-800:])
            assert lines and lines[-1].startswith("error: ") and says in lines[-1], lines[-3:]
            assert "Traceback" not in proc.stderr
        assert contract.tree(ro) == before
        assert stat.S_IMODE(secret.stat().st_mode) == 0
    finally:
        for p in (root / "readonly",):
            if p.exists():
                p.chmod(0o755)
        shutil.rmtree(root, ignore_errors=True)
