"""Plots of a trim window: attitude reference against actual, as in the thesis's Fig. 4.

Functions return a :class:`matplotlib.figure.Figure` built on the Agg canvas (no pyplot, no
display); the caller saves it. Angles are shown in degrees.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from quadtune.commands.trim import TrimResult, TrimRun, plot_file
from quadtune.core.errors import ConfigError
from quadtune.core.frames import EULER_AXES, deg_from_rad, wrap_pi

__all__ = ["trim_figure", "trim_comparison_figure", "save_trim_plot"]


def _draw(axes: Sequence, result: TrimResult, title: str) -> None:
    t = result.att_t_s
    eta = result.euler_rad
    ref = result.euler_ref_rad
    for i, ax in enumerate(axes):
        actual = eta[:, i]
        if ref is not None:
            # yaw: plot the reference unwrapped next to the actual angle
            reference = actual - wrap_pi(actual - ref[:, i])
            ax.plot(t, deg_from_rad(reference), "--", color="tab:orange", lw=1.2, label="reference")
            err = deg_from_rad(np.nanmean(wrap_pi(actual - ref[:, i])))
            ax.text(
                0.01,
                0.95,
                f"mean E = {err:+.3f} deg",
                transform=ax.transAxes,
                va="top",
                fontsize=8,
                bbox={"facecolor": "white", "alpha": 0.8, "linewidth": 0},
            )
        ax.plot(t, deg_from_rad(actual), color="tab:blue", lw=1.0, label="actual")
        ax.set_ylabel(f"{EULER_AXES[i]} [deg]")
        ax.grid(True, alpha=0.3)
    axes[0].set_title(title, fontsize=10)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time since log start [s]")


def _title(result: TrimResult) -> str:
    t0, t1 = result.window_s
    return f"{result.log_path.name}: window {t0:.1f}-{t1:.1f} s, method {result.method}"


def _draw_torque(ax: Any, result: TrimResult) -> None:
    """Method B: the normalised torque setpoint over the window and the mean it averaged."""
    t, sp = result.torque_t_s, result.torque_sp_norm
    if t is None or sp is None:
        return
    for i, color in enumerate(("tab:red", "tab:green", "tab:purple")):
        ax.plot(t, sp[:, i], color=color, lw=0.8, alpha=0.7, label=f"{'xyz'[i]} ({EULER_AXES[i]})")
        mean = float(np.nanmean(sp[:, i]))
        ax.axhline(mean, color=color, ls="--", lw=1.2)
    ax.set_ylabel("torque setpoint [norm]")
    ax.text(
        0.01,
        0.95,
        "dashed: window mean = method B's offset",
        transform=ax.transAxes,
        va="top",
        fontsize=8,
        bbox={"facecolor": "white", "alpha": 0.8, "linewidth": 0},
    )
    ax.legend(loc="upper right", fontsize=8, ncol=3)
    ax.grid(True, alpha=0.3)


def trim_figure(result: TrimResult) -> Figure:
    """Roll, pitch and yaw over the trim window: reference (dashed) against actual.

    Method B adds a fourth panel: the torque setpoint it averaged, with its means.
    """
    with_torque = result.torque_sp_norm is not None
    fig = Figure(figsize=(8.0, 8.5 if with_torque else 6.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(4 if with_torque else 3, 1, sharex=True)
    _draw(axes[:3], result, _title(result))
    if with_torque:
        axes[2].set_xlabel("")
        _draw_torque(axes[3], result)
        axes[3].set_xlabel("time since log start [s]")
    return fig


def trim_comparison_figure(before: TrimResult, after: TrimResult) -> Figure:
    """Two windows side by side (e.g. without and with the trim), shared angle scales."""
    fig = Figure(figsize=(13.0, 6.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 2, sharey="row")
    _draw(axes[:, 0], before, "before: " + _title(before))
    _draw(axes[:, 1], after, "after: " + _title(after))
    return fig


def save_trim_plot(run: TrimRun, path: Path) -> Path:
    """Save ``run``'s plot (side by side with the earlier log under ``--compare``).

    Returns the path written (:func:`~quadtune.commands.trim.plot_file`); the write is atomic.
    """
    import io

    from quadtune.fileio import atomic_write_bytes

    path = plot_file(path)
    if run.before is not None:
        fig = trim_comparison_figure(run.before, run.result)
    else:
        fig = trim_figure(run.result)
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lower().lstrip("."), dpi=120)
    try:
        atomic_write_bytes(path, buf.getvalue())
    except OSError as exc:
        raise ConfigError(f"--plot {path}: cannot write the plot ({exc.strerror})") from None
    return path
