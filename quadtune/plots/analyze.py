"""Figures of an ``analyze`` result, after the thesis's Figs. 4-7.

Every function takes an :class:`~quadtune.analysis.result.AnalysisResult` and returns a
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

from quadtune.analysis.compare import Comparison  # noqa: E402
from quadtune.analysis.result import AnalysisResult  # noqa: E402
from quadtune.core.frames import EULER_AXES, deg_from_rad, height_from_down  # noqa: E402
from quadtune.ulog import segments as seg  # noqa: E402

__all__ = [
    "path_figure",
    "altitude_figure",
    "tracking_error_figure",
    "speed_error_figure",
    "attitude_figure",
    "rates_figure",
    "thrust_motors_figure",
    "comparison_figure",
    "figures",
    "TITLES",
]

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
    """The time axis: ``--window`` exactly when given, else the flight with ``pad_s`` each side."""
    if r.requested_window_s is not None:
        return r.requested_window_s
    t0, t1 = r.flight[0].t0_s, r.flight[-1].t1_s
    return t0 - pad_s, t1 + pad_s


def _legend_outside(ax: Any, **kw: Any) -> None:
    """The legend right of the axes, off the data."""
    handles, _ = ax.get_legend_handles_labels()
    if handles:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0, **kw)


def _time_axes(ax: Any, r: AnalysisResult, labels: bool) -> None:
    """Shade the modes and set the time range of a time plot."""
    _shade_modes(ax, r, labels)
    ax.set_xlim(*_flight_span(r))
    ax.grid(True, alpha=0.3)


def _shade_modes(ax: Any, r: AnalysisResult, labels: bool) -> None:
    """Shade the flight-mode intervals; one legend entry per mode name."""
    names: list[str] = []
    for iv in seg.armed_mode_intervals(r.log):
        if iv.label not in names:
            names.append(iv.label)
    seen: set[str] = set()
    for iv in seg.armed_mode_intervals(r.log):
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


def _headline_mask(r: AnalysisResult) -> np.ndarray:
    """Kept local-position samples of the headline part (all kept samples without one)."""
    tr = r.track
    h = r.headline
    if h is None:
        return tr.kept
    return tr.kept & (tr.t_s >= h.t0_s) & (tr.t_s <= h.t1_s)


def _direction_arrows(ax: Any, r: AnalysisResult, n: int = 8) -> None:
    """Arrows along the flown path in the headline part, pointing the way the vehicle went."""
    tr = r.track
    idx = np.flatnonzero(_headline_mask(r))
    if idx.size < 3:
        return
    for i in idx[np.linspace(0, idx.size - 2, n).astype(int)]:
        p, q = tr.pos_ned_m[i], tr.pos_ned_m[min(i + 5, idx[-1])]
        if np.hypot(q[0] - p[0], q[1] - p[1]) < 1e-6:
            continue
        ax.annotate("", xy=(q[1], q[0]), xytext=(p[1], p[0]),
                    arrowprops={"arrowstyle": "-|>", "color": _FLOWN, "lw": 1.2})  # fmt: skip


def _map_view(ax: Any, pos: np.ndarray, cmd: np.ndarray | None) -> None:
    """Limits around the whole flown path (armed and airborne) and the commanded path, with a
    margin so that the markers at the edge stay in frame."""
    pts = [pos[np.isfinite(pos).all(axis=1), :2]]
    if cmd is not None:
        pts.append(cmd[np.isfinite(cmd).all(axis=1), :2])
    xy = np.vstack(pts) if any(p.size for p in pts) else np.zeros((0, 2))
    if not xy.size:
        return
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    pad = 0.08 * max(float(np.max(hi - lo)), 0.1)
    ax.set_xlim(lo[1] - pad, hi[1] + pad)
    ax.set_ylim(lo[0] - pad, hi[0] + pad)


def _at(r: AnalysisResult, t_s: float) -> np.ndarray | None:
    """The flown position (N, E) at the first kept sample at or after ``t_s``."""
    tr = r.track
    idx = np.flatnonzero(tr.kept & (tr.t_s >= t_s))
    return None if not idx.size else tr.pos_ned_m[idx[0], :2]


def _lap_marks(ax: Any, r: AnalysisResult) -> None:
    """Where each lap starts (numbered) and where the steady part starts, on the map."""
    f = r.flown
    if f is None:
        return
    first = True
    for lap in f.laps:
        p = _at(r, lap.t0_s)
        if p is None:
            continue
        ax.plot(p[1], p[0], "o", ms=5, mfc="white", mec="k", mew=1.0,
                label="lap starts" if first else None, zorder=5)  # fmt: skip
        # laps of a closed curve start at about the same place: their numbers side by side
        ax.annotate(str(lap.index), xy=(p[1], p[0]), xytext=(5 + 8 * (lap.index - 1), 5),
                    textcoords="offset points", fontsize=8)  # fmt: skip
        first = False
    if f.steady is not None:
        p = _at(r, f.steady.t0_s)
        if p is not None:
            ax.plot(p[1], p[0], "*", ms=11, color="#e08b00", mec="k", mew=0.5,
                    label=f"steady from {f.steady.t0_s:.1f} s", zorder=6)  # fmt: skip


def path_figure(r: AnalysisResult) -> Figure:
    """Flown against commanded path: 3D and the XY (map) projection (thesis Figs. 6-7)."""
    fig = _figure(12.5, 5.5)
    fig.get_layout_engine().set(wspace=0.08)  # type: ignore[union-attr, call-arg]
    grid = fig.add_gridspec(1, 2, width_ratios=(1.0, 1.15))
    ax3 = fig.add_subplot(grid[0], projection="3d")
    ax2 = fig.add_subplot(grid[1])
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
        ax2.plot(pos[0, 1], pos[0, 0], "^", color=_FLOWN, ms=7, label="take-off", zorder=5,
                 clip_on=False)  # fmt: skip
    _direction_arrows(ax2, r)
    _lap_marks(ax2, r)
    _map_view(ax2, pos, cmd)
    ax3.set_xlabel("east [m]", labelpad=6)
    ax3.set_ylabel("north [m]", labelpad=6)
    ax3.set_zlabel("height [m]", labelpad=2)
    ax3.set_title("3D, armed and airborne")
    ax2.set_xlabel("east [m]")
    ax2.set_ylabel("north [m]")
    ax2.set_aspect("equal", adjustable="box")
    ax2.grid(True, alpha=0.3)
    ax2.set_title("XY projection (arrows: direction of travel)")
    _legend_outside(ax2)
    fig.suptitle(_title(r))
    return fig


def altitude_figure(r: AnalysisResult) -> Figure:
    """Height flown and commanded against time, shaded by flight mode."""
    fig = _figure(11, 4)
    ax = fig.add_subplot()
    tr = r.track
    _time_axes(ax, r, labels=True)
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
    _legend_outside(ax)
    ax.set_title(f"Altitude - {_title(r)}  (dotted: airborne while armed)")
    return fig


def tracking_error_figure(r: AnalysisResult) -> Figure:
    """Horizontal and vertical tracking error of the kept samples, shaded by flight mode."""
    fig = _figure(11, 5.5)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    tr = r.track
    xy_label = "cross-track [m] (+ out/left)" if r.reference == "config" else "|xy error| [m]"
    z_label = "altitude error [m]" if r.reference == "config" else "z error [m] (down)"
    h = r.headline
    stats = h.tracking if h is not None else r.tracking
    part = "steady" if h is not None and h.name == "steady" else "headline"
    for ax, e, label, rms in (
        (ax1, tr.err_xy_m, xy_label, stats.rms_xy_m),
        (ax2, tr.err_z_m, z_label, stats.rms_z_m),
    ):
        _time_axes(ax, r, labels=ax is ax1)
        ax.plot(tr.t_s, e, color=_FLOWN, lw=1.0)
        if h is not None:
            ax.axvline(h.t0_s, color="k", lw=0.8, ls=":", label=f"{part} from / to")
            ax.axvline(h.t1_s, color="k", lw=0.8, ls=":")
        if np.isfinite(rms):
            ax.axhline(rms, color=_CMD, lw=0.8, ls="--", label=f"RMS {part} {rms:.3f} m")
            if ax is ax2 or r.reference == "config":
                ax.axhline(-rms, color=_CMD, lw=0.8, ls="--")
        ax.set_ylabel(label)
        _legend_outside(ax)
    if not tr.kept.any():
        ax1.text(0.5, 0.5, "no kept samples", transform=ax1.transAxes, ha="center")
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
        _time_axes(ax, r, labels=k == 0)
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
    _legend_outside(axes[0])
    axes[-1].set_xlabel("t [s] since log start (green: hover segments, E = mean actual - setpoint)")
    axes[0].set_title(f"Attitude - {_title(r)}")
    return fig


def figures(r: AnalysisResult) -> dict[str, Figure]:
    """Every analyze figure by file stem."""
    return {
        "path_3d_xy": path_figure(r),
        "altitude": altitude_figure(r),
        "tracking_error": tracking_error_figure(r),
        "speed_error": speed_error_figure(r),
        "attitude": attitude_figure(r),
        "rates": rates_figure(r),
        "thrust_motors": thrust_motors_figure(r),
    }


#: Each figure's title in the report, by file stem.
TITLES = {
    "path_3d_xy": "Flown and commanded path",
    "altitude": "Altitude",
    "tracking_error": "Tracking error",
    "speed_error": "Speed error",
    "attitude": "Attitude setpoint and actual",
    "rates": "Rate-loop tracking",
    "thrust_motors": "Thrust and motors, saturation marked",
    "comparison": "Comparison of the two flights",
}


def comparison_figure(c: Comparison) -> Figure:
    """Both flights overlaid: XY paths and the horizontal error against time since each
    headline part's start."""
    fig = _figure(12, 5)
    ax1 = fig.add_subplot(1, 2, 1)
    ax2 = fig.add_subplot(1, 2, 2)
    for r, name, color in ((c.a, "A", _FLOWN), (c.b, "B", "#dd8452")):
        tr = r.track
        sel = _headline_mask(r)
        label = f"{name}: {r.log.path.name}"
        ax1.plot(tr.pos_ned_m[sel, 1], tr.pos_ned_m[sel, 0], color=color, lw=1.0, label=label)
        t0 = r.headline.t0_s if r.headline is not None else 0.0
        ax2.plot(tr.t_s[sel] - t0, tr.err_xy_m[sel], color=color, lw=0.9, label=label)
    cmd = c.a.commanded_path_ned_m
    if cmd is not None:
        ax1.plot(cmd[:, 1], cmd[:, 0], color=_CMD, lw=1.4, ls="--", label="commanded (A)")
    ax1.set_xlabel("east [m]")
    ax1.set_ylabel("north [m]")
    ax1.set_aspect("equal", adjustable="datalim")
    ax1.grid(True, alpha=0.3)
    ax1.set_title("XY, headline parts")
    ax2.set_xlabel("t [s] since the headline part's start")
    ax2.set_ylabel("cross-track [m]" if c.a.reference == "config" else "|xy error| [m]")
    ax2.grid(True, alpha=0.3)
    ax2.set_title("Horizontal error")
    _legend_outside(ax2)
    fig.suptitle(f"A {c.a.log.path.name} against B {c.b.log.path.name}")
    return fig


#: A motor command at or above this (of its maximum), or at or below 1 - this, is saturated.
MOTOR_SATURATION = 0.98


def speed_error_figure(r: AnalysisResult) -> Figure:
    """Speed error against time: tangential speed - v_ref (config), or |v_xy| - |v_sp,xy| (PX4)."""
    fig = _figure(11, 3.8)
    ax = fig.add_subplot()
    tr = r.track
    _time_axes(ax, r, labels=True)
    if tr.err_speed_m_s is not None:
        e, label = tr.err_speed_m_s, "speed error [m/s]: tangential - v_ref"
    else:
        vel = np.gradient(tr.ref_pos_ned_m, tr.t_s, axis=0) if tr.t_s.size > 1 else tr.ref_pos_ned_m
        flown = (
            np.hypot(*np.gradient(tr.pos_ned_m, tr.t_s, axis=0)[:, :2].T)
            if tr.t_s.size > 1
            else vel[:, 0]
        )
        e = np.where(tr.kept, flown - np.hypot(vel[:, 0], vel[:, 1]), np.nan)
        label = "speed error [m/s]: |v_xy| - |v_sp,xy|"
    ax.plot(tr.t_s, e, color=_FLOWN, lw=1.0, label="speed error")
    h = r.headline
    if h is not None and np.isfinite(h.tracking.rms_speed_m_s):
        ax.axhline(h.tracking.rms_speed_m_s, color=_CMD, lw=0.8, ls="--", label="RMS (headline)")
        ax.axhline(-h.tracking.rms_speed_m_s, color=_CMD, lw=0.8, ls="--")
    ax.set_ylabel(label)
    ax.set_xlabel("t [s] since log start")
    ax.set_title(f"Speed error - {_title(r)}")
    _legend_outside(ax)
    return fig


def rates_figure(r: AnalysisResult) -> Figure:
    """Rate-loop tracking: vehicle_rates_setpoint against vehicle_angular_velocity [deg/s]."""
    fig = _figure(11, 7)
    axes = fig.subplots(3, 1, sharex=True)
    log = r.log
    sp, om = log.rates_sp_frd_rad_s, log.omega_frd_rad_s
    for k, ax in enumerate(axes):
        _time_axes(ax, r, labels=k == 0)
        if sp is not None:
            ax.plot(
                sp.t_s, deg_from_rad(sp.values[:, k]), color=_CMD, lw=0.9, ls="--", label="setpoint"
            )
        if om is not None:
            ax.plot(om.t_s, deg_from_rad(om.values[:, k]), color=_FLOWN, lw=0.8, label="measured")
        ax.set_ylabel(f"{('roll', 'pitch', 'yaw')[k]} rate [deg/s]")
    if sp is None:
        axes[0].text(
            0.5,
            0.5,
            "no vehicle_rates_setpoint in the log",
            transform=axes[0].transAxes,
            ha="center",
        )
    _legend_outside(axes[0])
    axes[-1].set_xlabel("t [s] since log start")
    axes[0].set_title(f"Rate loop (FRD body rates) - {_title(r)}")
    return fig


def saturation_episodes(t_s: np.ndarray, motors: np.ndarray) -> list[tuple[float, float]]:
    """[t0, t1] of each run of samples with any motor at or beyond MOTOR_SATURATION of its range."""
    with np.errstate(invalid="ignore"):
        sat = np.asarray(
            ((motors >= MOTOR_SATURATION) | (motors <= 1 - MOTOR_SATURATION)).any(axis=1)
        )
    return [(float(t_s[i0]), float(t_s[min(i1, t_s.size - 1)])) for i0, i1 in seg.runs(sat)]


def thrust_motors_figure(r: AnalysisResult) -> Figure:
    """Normalised thrust setpoint and actuator_motors, saturation episodes marked in red."""
    fig = _figure(11, 6)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    log = r.log
    _time_axes(ax1, r, labels=True)
    _time_axes(ax2, r, labels=False)
    if log.thrust_sp_norm is not None:
        th = log.thrust_sp_norm
        ax1.plot(th.t_s, -th.values, color=_FLOWN, lw=0.9, label="thrust setpoint (up)")
    ax1.set_ylabel("thrust [normalised]")
    m = log.motors_norm
    if m is not None and len(m):
        air = seg.flight_mask(log, m.t_s)
        for k in range(m.values.shape[1]):
            ax2.plot(
                m.t_s,
                m.values[:, k],
                lw=0.7,
                color=_PALETTE[k % len(_PALETTE)],
                label=f"motor {k + 1}",
            )
        for n, (t0, t1) in enumerate(saturation_episodes(m.t_s[air], m.values[air])):
            for ax in (ax1, ax2):
                ax.axvspan(t0, max(t1, t0 + 0.05), color="#d62728", alpha=0.35, lw=0,
                           label="saturated" if n == 0 and ax is ax2 else None)  # fmt: skip
    else:
        ax2.text(0.5, 0.5, "no actuator_motors in the log", transform=ax2.transAxes, ha="center")
    ax2.set_ylabel("motor command [0..1]")
    ax2.set_xlabel("t [s] since log start")
    _legend_outside(ax1)
    _legend_outside(ax2)
    ax1.set_title(f"Thrust and motors - {_title(r)}")
    return fig
