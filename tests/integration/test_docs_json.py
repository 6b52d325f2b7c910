"""Every key of every ``--json`` document is defined on its command's docs page.

simulate, design, analyze and trim are checked beside their other documentation tests
(test_docs.py, test_analyze_flown.py, test_trim_cli.py); these are the other commands: a key
counts as defined when the page names it in backticks.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from quadtune.cli import app

ROOT = Path(__file__).resolve().parents[2]
runner = CliRunner()


def _page(command: str) -> str:
    return (ROOT / "docs" / "commands" / f"{command}.md").read_text(encoding="utf-8")


def _undefined(keys: set[str], page: str) -> list[str]:
    """Keys the page names neither in backticks nor as a key of a JSON example."""

    def named(k: str) -> bool:
        return bool(re.search(rf"`{re.escape(k)}[`\[ .(]|\"{re.escape(k)}\":", page))

    return sorted(k for k in keys if not named(k))


def _keys(doc: Any, depth: int) -> set[str]:
    """The keys of a document down to ``depth`` levels of objects (first element of lists)."""
    if depth == 0:
        return set()
    if isinstance(doc, list):
        return _keys(doc[0], depth) if doc else set()
    if not isinstance(doc, dict):
        return set()
    out = set(doc)
    for v in doc.values():
        out |= _keys(v, depth - 1)
    return out


def test_every_identify_json_key_is_on_the_identify_page() -> None:
    data = ROOT / "tests" / "data" / "px4_sih"
    res = runner.invoke(
        app,
        ["identify", str(data / "sih_excite_short.ulg"), "--json"]
        + ["--config", str(ROOT / "configs" / "sih_circle.yaml")],
    )
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    estimates = [doc[k] for k in ("hover_thrust", "drag_coeff_n_s_m", "motor_time_constant_s")]
    estimates += [doc["attitude_lag_s"]["roll"], doc["rate_step_response"]["roll"]]
    keys = set(doc).union(*estimates)
    assert _undefined(keys, _page("identify")) == []


def test_every_upload_json_key_is_on_the_upload_page(tmp_path) -> None:
    res = runner.invoke(
        app,
        ["upload", str(ROOT / "configs" / "thesis_circle.yaml"), "--export"]
        + [str(tmp_path / "planned.params"), "--json"],
    )
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["mode"] == "export"
    assert _undefined(_keys(doc, 2), _page("upload")) == []


def test_every_sitl_json_key_is_on_the_sitl_page() -> None:
    from quadtune.commands.sitl import SitlResult
    from quadtune.render.sitl import sitl_json

    res = SitlResult(Path("x.ulg"), "duration", 1.0, 1.0, 1.0, events=(), param_changes=())
    assert _undefined(set(sitl_json(res)), _page("sitl")) == []


@pytest.mark.slow
def test_every_fly_json_key_is_on_the_fly_page() -> None:
    from helpers.fake_px4 import FakeOffboardLink, FakePX4

    from quadtune.commands.fly import run_flight
    from quadtune.config import load_config
    from quadtune.offboard.flight import Flight, FlyOptions
    from quadtune.render.fly import fly_json

    s = load_config(ROOT / "configs" / "thesis_circle.yaml")
    opts = FlyOptions(takeoff_m=0.85, duration_s=12.0)
    doc = fly_json(run_flight(Flight(s, FakeOffboardLink(FakePX4()), opts, "fake")))
    keys = _keys(doc, 1) | _keys(doc["tracking"], 2) | _keys(doc["param_changes"], 1)
    assert doc["tracking"] and _undefined(keys, _page("fly")) == []


@pytest.mark.slow
def test_every_sweep_summary_key_is_on_the_sweep_page(tmp_path) -> None:
    res = runner.invoke(
        app,
        ["sweep", str(ROOT / "configs" / "thesis_circle.yaml"), "--grid", "gains.k_f=1:2:2"]
        + ["-n", "2", "--set", "simulation.duration_s=2", "--no-plots", "--json"]
        + ["--out", str(tmp_path / "sweep")],
    )
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    keys = set(doc) | set(doc["best"][0]) | set(doc["robust"])
    keys -= {"gains.k_f", "simulation.seed", "worst_rms_xy_m", "median_rms_xy_m"}  # swept, metric
    assert _undefined(keys, _page("sweep")) == []
