"""``quadtune simulate``: load a scenario, fly it, write the ULog, metrics.json and plots."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadtune.config import load_config
from quadtune.core.params import Scenario
from quadtune.fileio import atomic_write_text


@dataclass
class SimulationOutput:
    """Where the outputs went and what they say."""

    out_dir: Path
    metrics: dict[str, Any]
    files: list[Path] = field(default_factory=list)


def default_out_dir(config: Path) -> Path:
    """logs/<config name>/"""
    return Path("logs") / config.stem


def run_simulation(
    config: Path,
    out_dir: Path | None = None,
    overrides: Sequence[str] = (),
    plots: bool = True,
    progress: Callable[[float], None] | None = None,
) -> SimulationOutput:
    """Simulate ``config``; the ULog and metrics are written even when the run diverged."""
    scenario = load_config(config, overrides)
    out = out_dir if out_dir is not None else default_out_dir(config)
    return simulate_scenario(scenario, out, config.stem, plots, progress)


def simulate_scenario(
    scenario: Scenario,
    out: Path,
    name: str,
    plots: bool = True,
    progress: Callable[[float], None] | None = None,
) -> SimulationOutput:
    """Fly a validated scenario; write ``out/<name>.ulg``, ``out/metrics.json`` and plots."""
    from quadtune.sim.metrics import deviations, fly, guaranteed
    from quadtune.sim.ulog_out import write_sim_ulog

    out.mkdir(parents=True, exist_ok=True)
    result, metrics = fly(scenario, progress)
    files = [out / f"{name}.ulg", out / "metrics.json"]
    write_sim_ulog(result, files[0])
    write_json_atomic(files[1], metrics)
    if plots and len(result.log["t_s"]) > 1:
        from quadtune.plots.simulate import save_all

        actual = deviations(result)
        files += save_all(
            result, {"actual": actual, "guaranteed": guaranteed(result, actual["t_s"])}, out
        )
    return SimulationOutput(out, metrics, files)


def write_json_atomic(path: Path, data: Any) -> None:
    """Write JSON atomically, so a crash never leaves half a file."""
    atomic_write_text(path, json.dumps(data, indent=2) + "\n")
