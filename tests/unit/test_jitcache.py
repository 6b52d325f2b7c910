"""The compile note: said once on a cold numba cache, never on a warm one, never on stdout."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from quadtune.cli import app, progress
from quadtune.sim import jitcache

NOTE = "note: compiling the simulator (first run on this machine, about 25 s)"


def test_an_empty_cache_dir_is_cold_and_the_loop_sources_are_known(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert not jitcache.is_warm() and jitcache.cache_location() == tmp_path
    assert all((jitcache.PACKAGE / s).is_file() for s in jitcache.SOURCES)
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "compiled_loop.fly_kernel-199.py311.nbi").write_bytes(b"")  # newer than it
    assert jitcache.is_warm() == (jitcache.sources_digest() == _stamp())


def _stamp() -> str:
    p = jitcache.CACHE_DIR / "compiled_loop.sources.sha256"
    return p.read_text() if p.is_file() else ""


@pytest.fixture
def cold(monkeypatch):
    """A cold cache whose compile is instant (the real one takes about 25 s)."""
    import sys

    compiled: list[int] = []
    monkeypatch.delitem(sys.modules, "quadtune.sim.compiled_loop", raising=False)
    monkeypatch.setattr(jitcache, "is_warm", lambda: False)
    monkeypatch.setattr(progress, "_compile_engine", lambda: compiled.append(1))
    return compiled


def test_warm_up_says_it_is_compiling_on_stderr_then_exits(cold):
    res = CliRunner().invoke(app, ["--warm-up"])
    assert res.exit_code == 0, res.output
    assert res.stderr.splitlines() == [NOTE] and cold == [1]
    assert res.stdout.startswith("the simulator is compiled; numba's cache: ")


def test_a_cold_simulate_notes_the_compile_once_and_json_stays_json(cold, tmp_path, monkeypatch):
    import json

    argv = ["simulate", "thesis_circle", "--out", str(tmp_path), "--no-plots", "--json"]
    res = CliRunner().invoke(app, [*argv, "--set", "simulation.duration_s=0.5"])
    assert res.exit_code == 0, res.output
    assert res.stderr.splitlines().count(NOTE) == 1 and cold == [1]
    assert json.loads(res.stdout)["duration_planned_s"] == 0.5


def test_a_bad_config_is_refused_before_any_compile(cold, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("movement: {z_ref_m: 1e300}\n")
    res = CliRunner().invoke(app, ["simulate", str(bad), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and NOTE not in res.stderr and cold == []
    assert res.stderr.splitlines()[-1].startswith(f"error: {bad}: movement.z_ref_m: ")
