"""Sweep figures from a table built by hand: which plots a sweep's shape gets, and their data."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pandas as pd

from quadtune.commands import sweep as sw
from quadtune.plots import sweep as plots

CONFIG = Path("configs/bench_circle.yaml")


def _result(grid: tuple[sw.GridAxis, ...], draws: int, diverged_run: int | None) -> sw.SweepResult:
    vary = (sw.Vary("vehicle.mass_kg", "uniform", (0.9, 1.1)),) if draws > 1 else ()
    spec = sw.SweepSpec(CONFIG, grid=grid, vary=vary, draws=draws)
    rows = []
    points = list(itertools.product(*[a.values for a in grid]))
    for g, point in enumerate(points):
        for d in range(draws):
            run = g * draws + d
            row = {"run": run, "grid_point": g, "draw": d, sw.SEED_KEY: d}
            row.update(zip([a.key for a in grid], point, strict=True))
            row["vehicle.mass_kg"] = 1.0 + 0.01 * d
            row["rms_xy_m"] = 0.01 * (g + 1) + 0.001 * d
            row["diverged"] = "at t=1.000 s: the state became NaN" if run == diverged_run else None
            rows.append(row)
    return sw.SweepResult(spec, pd.DataFrame(rows), {})


def test_two_grid_axes_give_a_heatmap_of_the_worst_case_with_diverged_cells() -> None:
    grid = (
        sw.GridAxis("gains.k_f", (1.0, 2.0)),
        sw.GridAxis("movement.v_ref_m_s", (0.2, 0.4, 0.6)),
    )
    res = _result(grid, draws=3, diverged_run=4)  # grid point 1: k_f=1, v_ref=0.4
    fig = plots.heatmap_figure(res)
    assert fig is not None
    z = fig.axes[0].images[0].get_array()
    assert z.shape == (2, 3)
    assert np.ma.is_masked(z[0, 1]) or not math.isfinite(float(z[0, 1]))
    assert float(z[1, 2]) == 0.01 * 6 + 0.002  # the worst of its three draws
    assert set(plots.figures(res)) == {"heatmap", "monte_carlo", "envelope"}


def test_one_axis_grid_alone_gets_no_monte_carlo_plot_and_no_heatmap() -> None:
    res = _result((sw.GridAxis("gains.k_f", (1.0, 2.0, 3.0)),), draws=1, diverged_run=None)
    assert plots.figures(res) == {}


def test_envelope_is_the_best_over_the_other_axes_at_each_speed() -> None:
    grid = (sw.GridAxis("gains.k_f", (1.0, 2.0)), sw.GridAxis("movement.v_ref_m_s", (0.2, 0.4)))
    res = _result(grid, draws=1, diverged_run=None)
    fig = plots.envelope_figure(res)
    assert fig is not None
    envelope = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == "envelope (best)"][0]
    assert list(envelope.get_ydata()) == [0.01, 0.02]  # k_f=1's points are the lower ones


def test_save_all_writes_the_pngs(tmp_path: Path) -> None:
    res = _result((sw.GridAxis("gains.k_f", (1.0, 2.0)),), draws=2, diverged_run=None)
    paths = plots.save_all(res, tmp_path)
    assert [p.name for p in paths] == ["monte_carlo.png"]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
