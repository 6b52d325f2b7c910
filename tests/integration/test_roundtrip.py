"""simulate -> ULog -> analyze: the same samples give the same numbers."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from quadtune.cli import app

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
runner = CliRunner()


@pytest.mark.parametrize(
    "config, overrides",
    [
        ("thesis_circle.yaml", []),
        ("superellipse_regions.yaml", ["simulation.duration_s=12"]),
        ("thesis_circle.yaml", ["controller.type=se3", "simulation.duration_s=8"]),
    ],
)
def test_analyze_with_the_config_reproduces_simulate_metrics(tmp_path, config, overrides) -> None:
    sets = [a for o in overrides for a in ("--set", o)]
    res = runner.invoke(
        app,
        ["simulate", str(CONFIGS / config), "--out", str(tmp_path), "--json", "--no-plots", *sets],
    )
    assert res.exit_code == 0, res.output
    sim = json.loads(res.stdout)
    t0, t1 = sim["steady_window_s"]
    log = tmp_path / f"{Path(config).stem}.ulg"
    res = runner.invoke(
        app,
        [
            "analyze",
            str(log),
            "--config",
            str(CONFIGS / config),
            *sets,
            "--window",
            f"{t0}:{t1}",
            "--json",
        ],
    )
    assert res.exit_code == 0, res.output
    ana = json.loads(res.stdout)
    assert ana["n_samples"] == sim["n_samples"]
    # same float32 samples, same window, same definitions: equal to 1e-6 relative (in fact exact)
    assert ana["rms_xy_m"] == pytest.approx(sim["rms_xy_m"], rel=1e-6)
    assert ana["rms_z_m"] == pytest.approx(sim["rms_z_m"], rel=1e-6)
