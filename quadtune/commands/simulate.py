"""``quadtune simulate``: load a scenario, fly it, write the ULog and metrics.json.

The plots of the run are :func:`quadtune.plots.simulate.save_run`'s, called by the CLI.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadtune.config import load_config
from quadtune.core.errors import ConfigError, SimulationDiverged
from quadtune.core.numbers import json_safe
from quadtune.core.params import Scenario
from quadtune.fileio import atomic_write_text, check_writable
from quadtune.resources import scenario_path

if TYPE_CHECKING:
    from quadtune.sim.run import SimResult


@dataclass(frozen=True)
class SimulationOutput:
    """What a run says (``metrics``, as in metrics.json), where its files went, and the run."""

    out_dir: Path
    metrics: dict[str, Any]
    files: tuple[Path, ...]
    sim: SimResult
    overrides: tuple[str, ...] = ()  # the --set overrides applied, as given
    overwritten: tuple[Path, ...] = ()  # files of an earlier run this one replaced


def default_out_dir(config: Path) -> Path:
    """logs/<config name>/"""
    return Path("logs") / config.stem


def run_simulation(
    config: Path,
    out_dir: Path | None = None,
    overrides: Sequence[str] = (),
    progress: Callable[[float], None] | None = None,
    limits: bool = True,
    before_compile: Callable[[], None] | None = None,
) -> SimulationOutput:
    """Simulate ``config``; the ULog and metrics are written even when the run diverged.

    A diverged run raises :class:`SimulationDiverged` after writing, with the output attached.
    With ``limits``, a run estimated beyond the memory or time limit is refused before it starts.
    ``before_compile`` runs once the inputs are checked, before the engine is first imported
    (the CLI's "compiling" note).
    """
    config = scenario_path(Path(config))
    out = out_dir if out_dir is not None else default_out_dir(config)
    check_writable(out, "output directory", ConfigError, directory=True)
    scenario = load_config(config, overrides)
    if limits:
        check_run_size(scenario, str(config))
    if before_compile is not None:
        before_compile()
    return simulate_scenario(
        scenario, out, config.stem, progress, source=str(config), overrides=overrides
    )


def simulate_scenario(
    scenario: Scenario,
    out: Path,
    name: str,
    progress: Callable[[float], None] | None = None,
    source: str | None = None,
    overrides: Sequence[str] = (),
) -> SimulationOutput:
    """Fly a validated scenario; write ``out/<name>.ulg`` and ``out/metrics.json``.

    A diverged run raises :class:`SimulationDiverged` (naming ``source``, default ``name``)
    after writing, with the output attached.
    """
    from quadtune.commands.sim_ulog import write_sim_ulog
    from quadtune.sim.metrics import fly

    out.mkdir(parents=True, exist_ok=True)
    result, raw = fly(scenario, progress)
    metrics = json_safe(raw)
    files = [out / f"{name}.ulg", out / "metrics.json"]
    overwritten = tuple(f for f in files if f.exists())
    write_sim_ulog(result, files[0])
    write_json_atomic(files[1], metrics)
    output = SimulationOutput(out, metrics, tuple(files), result, tuple(overrides), overwritten)
    if metrics["diverged"]:
        msg = f"{source or name}: simulation stopped {metrics['diverged']}; partial log kept"
        raise SimulationDiverged(msg, partial=output)
    return output


def check_run_size(scenario: Scenario, source: str) -> None:
    """A ConfigError with the estimate when the run is beyond the memory or time limit."""
    from quadtune.sim.run import estimate_run

    est = estimate_run(scenario)
    over = est.over_limits()
    if over is not None:
        sim = scenario.simulation
        raise ConfigError(
            f"{source}: the run would need {over}: {est.steps:.3g} steps of dt_s={sim.dt_s:g} s"
            f" over duration_s={sim.duration_s:g} s, {est.log_rows:.3g} logged rows;"
            " shorten it, or pass --no-limits to run it anyway"
        )


def write_json_atomic(path: Path, data: Any) -> None:
    """Write JSON atomically, so a crash never leaves half a file; NaN is never written."""
    atomic_write_text(path, json.dumps(json_safe(data), indent=2, allow_nan=False) + "\n")
