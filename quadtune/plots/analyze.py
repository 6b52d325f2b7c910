"""Figures of an ``analyze`` result, after the thesis's Figs. 4-7.

Every function takes an :class:`~quadtune.commands.analyze.AnalysisResult` and returns a
:class:`matplotlib.figure.Figure` on the Agg canvas. Plots show heights positive up and the
horizontal plane as a map (east to the right, north up); angles in degrees.
"""

from __future__ import annotations

from typing import Any

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from quadtune.commands.analyze import AnalysisResult  # noqa: E402
from quadtune.core.frames import EULER_AXES, deg_from_rad, height_from_down  # noqa: E402
from quadtune.ulog import segments as seg  # noqa: E402

__all__ = ["path_figure", "altitude_figure", "tracking_error_figure", "attitude_figure", "figures"]

_PALETTE = ("#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860", "#da8bc3", "#8c8c8c")
_FLOWN, _CMD = "#1f4e9c", "#d62728"


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _title(r: AnalysisResult) -> str:
    if r.reference == "config":
        ref = f"config {r.reference_source}"
    else:
        ref = "PX4 setpoint" if r.reference_source else "no position setpoint in the log"
    return f"{r.log.path.name} - against {ref}"


def _flight_span(r: AnalysisResult, pad_s: float = 2.0) -> tuple[float, float]:
    if r.window_s is not None and r.tracking.n_samples:
        t0, t1 = r.window_s
    else:
        t0, t1 = r.flight[0].t0_s, r.flight[-1].t1_s
    return t0 - pad_s, t1 + pad_s


def _shade_modes(ax: Any, r: AnalysisResult, labels: bool) -> None:
    """Shade the flight-mode intervals; one legend entry per mode name."""
    names: list[str] = []
    for iv in seg.mode_intervals(r.log):
        if iv.label not in names:
            names.append(iv.label)
    seen: set[str] = set()
    for iv in seg.mode_intervals(r.log):
        color = _PALETTE[names.index(iv.label) % len(_PALETTE)]
        label = iv.label if labels and iv.label not in seen else None
        seen.add(iv.label)
        ax.axvspan(iv.t0_s, iv.t1_s, color=color, alpha=0.12, lw=0, label=label)


def _commanded(r: AnalysisResult) -> np.ndarray | None:
    """Commanded positions (N, 3) NED: the config's path, or PX4's interpolated setpoint."""
    if r.commanded_path_ned_m is not None:
        return r.commanded_path_ned_m
    ref = r.track.ref_pos_ned_m.copy()
    ref[~seg.flight_mask(r.log, r.track.t_s)] = np.nan  # NaN breaks the line at gaps
    return ref if np.isfinite(ref).all(axis=1).any() else None


def path_figure(r: AnalysisResult) -> Figure:
    """Flown against commanded path: 3D and the XY (map) projection (thesis Figs. 6-7)."""
    fig = _figure(12, 5.5)
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    tr = r.track
    fly = seg.flight_mask(r.log, tr.t_s)
    pos = tr.pos_ned_m[fly]
    cmd = _commanded(r)
    if cmd is not None:
        style: dict[str, Any] = {"color": _CMD, "lw": 1.6, "ls": "--", "label": "commanded"}
        ax3.plot(cmd[:, 1], cmd[:, 0], height_from_down(cmd[:, 2]), **style)
        ax2.plot(cmd[:, 1], cmd[:, 0], **style)
    ax3.plot(pos[:, 1], pos[:, 0], height_from_down(pos[:, 2]), color=_FLOWN, lw=1.0, label="flown")
    ax2.plot(pos[:, 1], pos[:, 0], color=_FLOWN, lw=1.0, label="flown")
    if pos.size:
        ax2.plot(pos[0, 1], pos[0, 0], "^", color=_FLOWN, ms=6, label="take-off")
    ax3.set_xlabel("east [m]")
    ax3.set_ylabel("north [m]")
    ax3.set_zlabel("height [m]")
    ax3.set_title("3D, armed and airborne")
    ax2.set_xlabel("east [m]")
    ax2.set_ylabel("north [m]")
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.grid(True, alpha=0.3)
    ax2.set_title("XY projection")
    ax2.legend(loc="best", fontsize=8)
    fig.suptitle(_title(r))
    return fig


def altitude_figure(r: AnalysisResult) -> Figure:
    """Height flown and commanded against time, shaded by flight mode."""
    fig = _figure(11, 4)
    ax = fig.add_subplot()
    tr = r.track
    _shade_modes(ax, r, labels=True)
    ax.plot(tr.t_s, height_from_down(tr.pos_ned_m[:, 2]), color=_FLOWN, lw=1.2, label="flown")
    if r.reference == "px4_setpoint":
        ax.plot(tr.t_s, height_from_down(tr.ref_pos_ned_m[:, 2]), color=_CMD, lw=1.2, ls="--",
                label="setpoint")  # fmt: skip
    else:
        ref = height_from_down(tr.pos_ned_m[:, 2]) - tr.err_z_m
        ax.plot(tr.t_s, ref, color=_CMD, lw=1.2, ls="--", label="z_ref (kept samples)")
    for iv in r.flight:
        ax.axvline(iv.t0_s, color="k", lw=0.6, ls=":")
        ax.axvline(iv.t1_s, color="k", lw=0.6, ls=":")
    ax.set_xlabel("t [s] since log start")
    ax.set_ylabel("height [m] (up)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=8, ncol=4)
    ax.set_title(f"Altitude - {_title(r)}  (dotted: airborne while armed)")
    return fig


def tracking_error_figure(r: AnalysisResult) -> Figure:
    """Horizontal and vertical tracking error of the kept samples, shaded by flight mode."""
    fig = _figure(11, 5.5)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    tr = r.track
    xy_label = "cross-track [m]" if r.reference == "config" else "|xy error| [m]"
    z_label = "altitude error [m]" if r.reference == "config" else "z error [m] (down)"
    for ax, e, label, rms in (
        (ax1, tr.err_xy_m, xy_label, r.tracking.rms_xy_m),
        (ax2, tr.err_z_m, z_label, r.tracking.rms_z_m),
    ):
        _shade_modes(ax, r, labels=ax is ax1)
        ax.plot(tr.t_s, e, color=_FLOWN, lw=1.0)
        if np.isfinite(rms):
            ax.axhline(rms, color=_CMD, lw=0.8, ls="--", label=f"RMS {rms:.3f} m")
            if ax is ax2:
                ax.axhline(-rms, color=_CMD, lw=0.8, ls="--")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", fontsize=8, ncol=5)
    if not tr.kept.any():
        ax1.text(0.5, 0.5, "no kept samples", transform=ax1.transAxes, ha="center")
    ax1.set_xlim(*_flight_span(r))
    ax2.set_xlabel("t [s] since log start")
    ax1.set_title(f"Tracking error - {_title(r)}")
    return fig


def attitude_figure(r: AnalysisResult) -> Figure:
    """Attitude setpoint against actual per axis, hover static errors marked (thesis Figs. 4-5)."""
    fig = _figure(11, 8)
    axes = fig.subplots(3, 1, sharex=True)
    att = r.att
    if att is None:
        axes[0].text(0.5, 0.5, "no attitude setpoint in the log", transform=axes[0].transAxes,
                     ha="center")  # fmt: skip
        return fig
    t0, t1 = _flight_span(r)
    sel = (att.t_s >= t0) & (att.t_s <= t1)
    t = att.t_s[sel]
    act = att.euler_rad[sel]
    # yaw unwrapped; its setpoint drawn as actual + wrapped error so both stay together
    act = act.copy()
    act[:, 2] = np.unwrap(act[:, 2])
    sp = act + att.err_rad[sel]
    for k, ax in enumerate(axes):
        ax.plot(t, deg_from_rad(sp[:, k]), color=_CMD, lw=1.0, ls="--", label="setpoint")
        ax.plot(t, deg_from_rad(act[:, k]), color=_FLOWN, lw=0.9, label="actual")
        for h in r.hover:
            ax.axvspan(h.t0_s, h.t1_s, color="#55a868", alpha=0.12, lw=0)
            if h.static_error_deg is None:
                continue
            ci = h.static_error_deg[k]
            ax.annotate(
                f"E = {ci.mean:+.3f} ± {ci.half_width:.3f}°",
                xy=(0.5 * (h.t0_s + h.t1_s), 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(0, -4),
                textcoords="offset points",
                ha="center",
                va="top",
                fontsize=8,
                color="#2d6a3e",
            )
        ax.set_ylabel(f"{EULER_AXES[k]} [deg]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="lower left", fontsize=8, ncol=2)
    axes[-1].set_xlabel("t [s] since log start (green: hover segments, E = mean actual - setpoint)")
    axes[0].set_title(f"Attitude - {_title(r)}")
    return fig


def figures(r: AnalysisResult) -> dict[str, Figure]:
    """Every analyze figure by file stem."""
    return {
        "path_3d_xy": path_figure(r),
        "altitude": altitude_figure(r),
        "tracking_error": tracking_error_figure(r),
        "attitude": attitude_figure(r),
    }
