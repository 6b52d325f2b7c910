"""Many scenarios in one call: every run's ``metrics.json`` mapping, no files written.

Each run is flown on its own (its own noise generator, seeded by ``simulation.seed``), so a run's
result depends only on its scenario, never on which other scenarios share the batch or in which
order: the results of one batch equal those of the same runs split into any chunks, bitwise.

A run that cannot be flown (a trajectory the law cannot use, or the vehicle reaching a point
where grad f = 0) or that diverges is a result with its reason, never an exception: a sweep
goes on past it.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from quadtune.core.errors import ConfigError
from quadtune.core.params import Scenario, Trajectory
from quadtune.core.trajectory import Curve, build_curve


@dataclass(frozen=True)
class BatchRun:
    """One run of a batch.

    ``metrics``: exactly the keys and values ``metrics.json`` has for that scenario (empty if
    the run could not start); ``diverged``: the reason with its time, or None; ``wall_s``: this
    run's compute time (s), from the scenario to its metrics.
    """

    metrics: dict[str, Any]
    diverged: str | None
    wall_s: float


def run_batch(scenarios: Sequence[Scenario], *, threads: int | None = None) -> list[BatchRun]:
    """Fly every scenario (no files written), in order, results independent of batch composition.

    The flights run in the compiled loop (:mod:`quadtune.sim.compiled_run`, which releases the
    GIL) on ``threads`` worker threads (None: one per available core); the ``ideal`` model flies
    its own loop. Curves are traced once per trajectory and start point.
    """
    n = threads if threads is not None else len(os.sched_getaffinity(0))
    if n <= 1 or len(scenarios) <= 1:
        return [_run_one(s) for s in scenarios]
    with ThreadPoolExecutor(max_workers=n) as pool:
        return list(pool.map(_run_one, scenarios))


@lru_cache(maxsize=64)
def _curve(trajectory: Trajectory, start_ne_m: tuple[float, float]) -> Curve:
    from quadtune.sim.polyline import nearest_on_polyline

    return build_curve(trajectory, start_ne_m, polyline_search=nearest_on_polyline)


def _run_one(scenario: Scenario) -> BatchRun:
    from quadtune.sim.metrics import compute_metrics
    from quadtune.sim.simulate import simulate

    t0 = time.perf_counter()
    try:
        start = scenario.initial.pos_ned_m
        result = simulate(scenario, curve=_curve(scenario.trajectory, (start[0], start[1])))
    except ConfigError as exc:
        return BatchRun({}, f"cannot fly: {exc}", time.perf_counter() - t0)
    metrics = compute_metrics(result, scenario.controller.type)
    return BatchRun(metrics, result.diverged, time.perf_counter() - t0)
