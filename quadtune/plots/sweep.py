"""Figures of a sweep: a heatmap over two grid axes, Monte Carlo spread, the speed envelope.

Each function takes a :class:`~quadtune.commands.sweep.SweepResult` and returns a Figure on
the Agg canvas, or None when the sweep does not have the shape the plot needs. With Monte Carlo
draws a grid point's value is its worst case over the draws (a diverged draw is worst of all).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from quadtune.commands.sweep import SweepResult, worst_case

V_REF_KEY = "movement.v_ref_m_s"
MAX_VIOLINS = 16  # more grid points than this: scatter against the varied keys instead


def _new_figure(size: tuple[float, float]) -> Figure:
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _monte_carlo(result: SweepResult) -> bool:
    return result.spec.draws > 1 or bool(result.spec.vary)


def _point_values(result: SweepResult) -> Any:
    """Per grid point: the grid key values and ``value`` (worst case, or the single run's)."""
    wc = worst_case(result.spec, result.table)
    return wc.assign(value=wc["worst"].replace(math.inf, np.nan))


def _label(result: SweepResult) -> str:
    m = result.spec.metric
    return f"worst {m} over {result.spec.draws} draws" if _monte_carlo(result) else m


def heatmap_figure(result: SweepResult) -> Figure | None:
    """The metric over the first two grid axes (exactly two axes); diverged cells marked x."""
    grid = result.spec.grid
    if len(grid) != 2:
        return None
    (ka, va), (kb, vb) = (grid[0].key, grid[0].values), (grid[1].key, grid[1].values)
    pv = _point_values(result)
    z = pv["value"].to_numpy(dtype=float).reshape(len(va), len(vb))
    fig = _new_figure((6.4, 5.0))
    ax = fig.add_subplot()
    mesh = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(vb)), [f"{v:.3g}" for v in vb], rotation=45)
    ax.set_yticks(range(len(va)), [f"{v:.3g}" for v in va])
    ax.set_xlabel(kb)
    ax.set_ylabel(ka)
    for i, j in zip(*np.nonzero(~np.isfinite(z)), strict=True):
        ax.text(j, i, "x", ha="center", va="center", color="red")
    fig.colorbar(mesh, ax=ax, label=_label(result))
    ax.set_title(f"{result.spec.config.name}: {_label(result)} (x = diverged)")
    return fig


def monte_carlo_figure(result: SweepResult) -> Figure | None:
    """Spread over the draws: a violin per grid point, or the metric against each varied key."""
    if not _monte_carlo(result):
        return None
    t = result.table
    metric = result.spec.metric
    ok = t[t["diverged"].isna() & t[metric].notna()]
    n_points = int(t["grid_point"].nunique())
    if n_points <= MAX_VIOLINS or not result.spec.vary:
        return _violins(result, ok, n_points)
    keys = [v.key for v in result.spec.vary][:3]
    fig = _new_figure((4.2 * len(keys), 3.8))
    for i, key in enumerate(keys):
        ax = fig.add_subplot(1, len(keys), i + 1)
        ax.scatter(ok[key], ok[metric], s=6, alpha=0.5)
        ax.set_xlabel(key)
        ax.set_ylabel(metric)
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"{result.spec.config.name}: {metric} over {len(ok)} runs (diverged not shown)")
    return fig


def _violins(result: SweepResult, ok: Any, n_points: int) -> Figure:
    metric = result.spec.metric
    fig = _new_figure((max(6.4, 0.7 * n_points + 2.0), 4.4))
    ax = fig.add_subplot()
    groups = [ok.loc[ok["grid_point"] == g, metric].to_numpy() for g in range(n_points)]
    pos = [g for g in range(n_points) if len(groups[g])]
    if pos:
        ax.violinplot([groups[g] for g in pos], positions=pos, showmedians=True)
    rng = np.random.default_rng(0)  # jitter only; fixed so the figure is reproducible
    for g in pos:
        ax.scatter(g + rng.uniform(-0.12, 0.12, len(groups[g])), groups[g], s=5, alpha=0.5)
    ax.set_xticks(range(n_points), [_point_label(result, g) for g in range(n_points)])
    ax.tick_params(axis="x", labelrotation=45 if result.spec.grid else 0)
    ax.set_ylabel(metric)
    ax.set_xlabel("grid point" if result.spec.grid else "")
    ax.grid(True, axis="y", alpha=0.3)
    ax.set_title(f"{result.spec.config.name}: {metric} over {result.spec.draws} draws")
    n_div = int(result.table["diverged"].notna().sum())
    if n_div:
        ax.text(
            0.99,
            0.98,
            f"{n_div} diverged runs not shown",
            transform=ax.transAxes,
            ha="right",
            va="top",
            fontsize=8,
            color="red",
        )
    return fig


def _point_label(result: SweepResult, g: int) -> str:
    if not result.spec.grid:
        return "all draws"
    row = result.table[result.table["grid_point"] == g].iloc[0]
    return "\n".join(f"{a.key.split('.')[-1]}={row[a.key]:.3g}" for a in result.spec.grid)


def envelope_figure(result: SweepResult) -> Figure | None:
    """Speed against the metric when v_ref is a grid axis: one line per other-axes point and
    the envelope (best over them at each speed)."""
    keys = [a.key for a in result.spec.grid]
    if V_REF_KEY not in keys:
        return None
    pv = _point_values(result)
    others = [k for k in keys if k != V_REF_KEY]
    fig = _new_figure((6.4, 4.4))
    ax = fig.add_subplot()
    if others:
        for vals, grp in pv.groupby(others, sort=True):
            vals = vals if isinstance(vals, tuple) else (vals,)
            name = ", ".join(
                f"{k.split('.')[-1]}={v:.3g}" for k, v in zip(others, vals, strict=True)
            )
            g = grp.sort_values(V_REF_KEY)
            ax.plot(g[V_REF_KEY], g["value"], lw=0.8, alpha=0.6, label=name)
    env = pv.groupby(V_REF_KEY, sort=True)["value"].min()
    ax.plot(env.index, env.to_numpy(), "k-o", lw=2, ms=4, label="envelope (best)")
    ax.set_xlabel("v_ref (m/s)")
    ax.set_ylabel(_label(result))
    ax.grid(True, alpha=0.3)
    if len(ax.get_lines()) <= 12:
        ax.legend(fontsize=7)
    ax.set_title(f"{result.spec.config.name}: speed envelope")
    return fig


def figures(result: SweepResult) -> dict[str, Figure]:
    """Every figure the sweep's shape allows, by name."""
    made = {
        "heatmap": heatmap_figure(result),
        "monte_carlo": monte_carlo_figure(result),
        "envelope": envelope_figure(result),
    }
    return {k: f for k, f in made.items() if f is not None}


def save_all(result: SweepResult, out_dir: Path) -> list[Path]:
    """Write the figures as PNGs into ``out_dir`` (each atomically); the paths written."""
    from quadtune.plots.files import pngs, write_pngs

    return write_pngs(pngs(figures(result)), out_dir)
