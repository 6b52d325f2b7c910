"""Plots of ``identify``: the attitude-lag fit against the data, and the rate step responses.

- ``attitude_lag.png``: per axis, the attitude setpoint, the response and the fitted first-order
  lag plus dead time over the flying time (degrees);
- ``rate_step_response.png``: per axis, the step response (Flight Review's weighted mode
  average) over the frames' histogram, 0-0.5 s, a line at 1, as PX4 Flight Review draws it
  (y from 0 to 2); the plain mean dotted.

Figures are built on the Agg canvas (no pyplot); :func:`save_identify_plots` writes the PNGs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from quadtune.commands.identify import AXES, IdentifyResult
from quadtune.core.errors import ConfigError
from quadtune.estimate.step_response import HIST_RANGE

__all__ = ["lag_figure", "step_figure", "save_identify_plots"]


def lag_figure(r: IdentifyResult) -> Figure:
    """Setpoint, response and fit per axis (axes without a fit say why)."""
    fig = Figure(figsize=(10, 7), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 1, sharex=True)
    for ax, axis in zip(axes, AXES, strict=True):
        tr = r.lag_traces.get(axis)
        est = r.attitude_lag[axis]
        if tr is None:
            ax.text(0.5, 0.5, est.reason or "no data", ha="center", va="center", fontsize=9,
                    transform=ax.transAxes, wrap=True)  # fmt: skip
        else:
            ax.plot(tr.t_s, np.degrees(tr.setpoint), "--", color="tab:orange", lw=1.0,
                    label="setpoint")  # fmt: skip
            ax.plot(tr.t_s, np.degrees(tr.response), color="tab:blue", lw=1.0, label="response")
            ax.plot(tr.t_s, np.degrees(tr.fitted), color="tab:green", lw=1.0, label="fit")
        d = est.detail
        label = axis
        if "time_constant_s" in d:
            label += (
                f": T {d['time_constant_s']:.3f} s + d {d['dead_time_s']:.3f} s, R^2 {d['r2']:.3f}"
            )
        ax.set_title(label, fontsize=9, loc="left")
        ax.set_ylabel(f"{axis} [deg]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time since log start [s]")
    fig.suptitle(f"{r.log_path.name}: attitude setpoint vs response", fontsize=10)
    return fig


def step_figure(r: IdentifyResult) -> Figure:
    """Rate step response per axis over the frames' histogram, 0-0.5 s, 0-2, a line at 1."""
    fig = Figure(figsize=(12, 3.8), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3, sharey=True)
    for ax, axis in zip(axes, AXES, strict=True):
        s = r.step_responses.get(axis)
        ax.axhline(1.0, color="black", alpha=0.5, lw=1.2)
        if s is None:
            reason = r.rate_step[axis].reason or "no data"
            ax.text(0.5, 0.5, reason, ha="center", va="center", fontsize=8, wrap=True,
                    transform=ax.transAxes)  # fmt: skip
        else:
            lo, hi = HIST_RANGE
            ax.imshow(s.histogram, origin="lower", aspect="auto", cmap="Blues", alpha=0.6,
                      extent=(0.0, float(s.t_s[-1]), lo, hi), vmin=0.0)  # fmt: skip
            ax.plot(s.t_s, s.mean, ":", color="tab:gray", lw=1.0, label="plain mean")
            ax.plot(
                s.t_s, s.response, color="tab:blue", lw=3.0, label=f"{axis} ({s.n_frames} frames)"
            )
            if s.rise_time_s is not None:
                ax.set_title(f"{axis}: rise {1000 * s.rise_time_s:.0f} ms,"
                             f" overshoot {s.overshoot_pct or 0:.0f} %", fontsize=9)  # fmt: skip
            ax.legend(loc="lower right", fontsize=8)
        ax.set_xlim(0, 0.5)
        ax.set_ylim(0, 2)
        ax.set_xlabel("[s]")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("strength")
    fig.suptitle(f"{r.log_path.name}: rate step response (Wiener deconvolution)", fontsize=10)
    return fig


def save_identify_plots(r: IdentifyResult, out_dir: Path) -> list[Path]:
    """Write ``attitude_lag.png`` and ``rate_step_response.png`` into ``out_dir``."""
    from quadtune.plots.files import pngs, write_pngs

    images = pngs({"attitude_lag": lag_figure(r), "rate_step_response": step_figure(r)})
    try:
        return write_pngs(images, out_dir)
    except OSError as exc:
        raise ConfigError(f"--plot {out_dir}: cannot write the plots ({exc.strerror})") from None
