"""``quadtune simulate``: load a scenario, fly it, write the ULog and metrics.json.

The run and its files are :func:`quadtune.sim_output.simulate_scenario`'s; the plots of the
run are :func:`quadtune.plots.simulate.save_run`'s, called by the CLI.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from quadtune.config import load_config
from quadtune.core.errors import ConfigError
from quadtune.core.params import Scenario
from quadtune.fileio import check_writable
from quadtune.resources import scenario_path
from quadtune.sim_output import SimulationOutput, default_out_dir, simulate_scenario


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


def check_run_size(scenario: Scenario, source: str) -> None:
    """A ConfigError with the estimate when the run is beyond the memory or time limit."""
    from quadtune.sim.simulate import estimate_run

    est = estimate_run(scenario)
    over = est.over_limits()
    if over is not None:
        sim = scenario.simulation
        raise ConfigError(
            f"{source}: the run would need {over}: {est.steps:.3g} steps of dt_s={sim.dt_s:g} s"
            f" over duration_s={sim.duration_s:g} s, {est.log_rows:.3g} logged rows;"
            " shorten it, or pass --no-limits to run it anyway"
        )
