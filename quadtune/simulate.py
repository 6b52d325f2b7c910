"""``quadtune simulate``: load a scenario, fly it, write the ULog, metrics.json and plots."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadtune.config import load_config
from quadtune.core.errors import SimulationDiverged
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
    """Simulate ``config``; the ULog and metrics are written even when the run diverged.

    A diverged run raises :class:`SimulationDiverged` after writing, with the output attached.
    """
    from quadtune.sim.metrics import compute_metrics, deviations, guaranteed
    from quadtune.sim.run import simulate
    from quadtune.sim.ulog_out import write_sim_ulog

    scenario = load_config(config, overrides)
    out = out_dir if out_dir is not None else default_out_dir(config)
    out.mkdir(parents=True, exist_ok=True)
    result = simulate(scenario, progress)
    metrics = compute_metrics(result, scenario.controller.type)
    files = [out / f"{config.stem}.ulg", out / "metrics.json"]
    write_sim_ulog(result, files[0])
    write_json_atomic(files[1], metrics)
    if plots and len(result.log["t_s"]) > 1:
        from quadtune.plots.simulate import save_all

        actual = deviations(result)
        files += save_all(
            result, {"actual": actual, "guaranteed": guaranteed(result, actual["t_s"])}, out
        )
    output = SimulationOutput(out, metrics, files)
    if metrics["diverged"]:
        msg = f"{config}: simulation stopped {metrics['diverged']}; partial log kept"
        raise SimulationDiverged(msg, partial=output)
    return output


def write_json_atomic(path: Path, data: Any) -> None:
    """Write JSON atomically, so a crash never leaves half a file."""
    atomic_write_text(path, json.dumps(data, indent=2) + "\n")
