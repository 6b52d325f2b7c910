"""A simulated run and its files: fly a validated scenario, write its ULog and metrics.json.

``simulate`` runs a config through it, ``sweep --rerun`` one row of a sweep; the ULog is
:func:`quadtune.ulog.sim_log.write_sim_ulog`'s.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadtune.core.errors import SimulationDiverged
from quadtune.core.numbers import json_safe
from quadtune.core.params import Scenario
from quadtune.fileio import atomic_write_text

if TYPE_CHECKING:
    from quadtune.sim.simulate import SimResult

__all__ = ["SimulationOutput", "default_out_dir", "simulate_scenario", "write_json_atomic"]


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
    from quadtune.sim.metrics import fly
    from quadtune.ulog.sim_log import write_sim_ulog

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


def write_json_atomic(path: Path, data: Any) -> None:
    """Write JSON atomically, so a crash never leaves half a file; NaN is never written."""
    atomic_write_text(path, json.dumps(json_safe(data), indent=2, allow_nan=False) + "\n")
