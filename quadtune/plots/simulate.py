"""Plots of a simulated flight, after the thesis's figures.

- :func:`path_3d_figure`: the flown path against the reference curve at z_ref, with both
  projected on the floor (Figs. 2 and 6);
- :func:`xy_figure`: the horizontal projection (Fig. 7);
- :func:`attitude_figure`: reference against actual roll, pitch and yaw (Figs. 4-5);
- :func:`transient_figure`: F(t), Z(t) and V(t) against their guaranteed closed forms, and the
  gap between them.

Functions return a :class:`matplotlib.figure.Figure` on the Agg canvas (no pyplot, no display);
only :func:`save_all` writes files.

Axes: positions are NED in the log; the plots show height positive up and keep the picture
right-handed, so a counter-clockwise path (seen from above) is drawn counter-clockwise. The
horizontal views are map views: ``y east`` to the right, ``x north`` up. The 3D view uses the
same east/north axes with height as the third (the conversion is
:func:`quadtune.core.frames.enu_from_ned`). Angles are in degrees, as everywhere at the edges.

Every line carries a gid (``reference``, ``flown``, ``floor_flown``, ``floor_reference``,
``actual``, ``guaranteed``, ``gap``) so callers and tests can find it.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from quadtune.core import frames
from quadtune.core.frames import EULER_AXES
from quadtune.core.metrics import tracking_errors
from quadtune.core.movement import MovementField
from quadtune.core.params import Trajectory

if TYPE_CHECKING:
    from quadtune.sim.simulate import SimResult
    from quadtune.sim_output import SimulationOutput

__all__ = [
    "path_3d_figure",
    "xy_figure",
    "attitude_figure",
    "transient_figure",
    "transient_series",
    "unit_of_f",
    "save_all",
]

_REF_STYLE: dict[str, Any] = {"color": "tab:orange", "ls": "--", "lw": 1.4}
_FLOWN_STYLE: dict[str, Any] = {"color": "tab:blue", "lw": 1.6}
_FLOOR_STYLE: dict[str, Any] = {"color": "0.55", "lw": 0.9}

FILENAMES = {
    "path_3d": "path_3d.png",
    "path_xy": "path_xy.png",
    "attitude": "attitude.png",
    "transients": "transients.png",
}


def _new_figure(size: tuple[float, float]) -> Figure:
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _reference_enu(result: SimResult) -> np.ndarray:
    """The reference curve as (M, 3) east, north, height: the path at z_ref(x, y)."""
    pts = result.curve.points_m
    z_ref, _ = MovementField(result.scenario.movement).refs(pts[:, 0], pts[:, 1])
    ned = np.column_stack([pts[:, 0], pts[:, 1], frames.down_from_height(z_ref)])
    return frames.enu_from_ned(ned)


def _z_ref_text(result: SimResult) -> str:
    m = result.scenario.movement
    if m.regions:
        return f"z_ref(x, y), default {m.z_ref_m:g} m"
    return f"z_ref = {m.z_ref_m:g} m"


def _scenario_text(result: SimResult) -> str:
    s = result.scenario
    text = f"{s.simulation.model}, {s.controller.type}, {s.simulation.control_rate_hz:g} Hz"
    if result.diverged:
        text += f"; stopped {result.diverged}"
    return text


def path_3d_figure(result: SimResult) -> Figure:
    """The flown path against the reference curve at z_ref, both projected on the floor."""
    fig = _new_figure((8.0, 7.0))
    ax = fig.add_subplot(projection="3d")
    ref = _reference_enu(result)
    flown = frames.enu_from_ned(result.log["pos_ned_m"])
    floor = min(0.0, float(np.nanmin(flown[:, 2])) if len(flown) else 0.0)

    # flown first, reference on top: a good track hides one under the other
    (line,) = ax.plot(flown[:, 0], flown[:, 1], np.full(len(flown), floor),
                      label="projections on the floor", **_FLOOR_STYLE)  # fmt: skip
    line.set_gid("floor_flown")
    (line,) = ax.plot(ref[:, 0], ref[:, 1], np.full(len(ref), floor), ls="--", **_FLOOR_STYLE)
    line.set_gid("floor_reference")
    (line,) = ax.plot(flown[:, 0], flown[:, 1], flown[:, 2], label="flown", **_FLOWN_STYLE)
    line.set_gid("flown")
    (line,) = ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], label=f"reference at {_z_ref_text(result)}",
                      **_REF_STYLE)  # fmt: skip
    line.set_gid("reference")
    if len(flown):
        ax.scatter(*flown[0], color="tab:green", s=25, depthshade=False, label="start")

    ax.set_xlabel("y east [m]")
    ax.set_ylabel("x north [m]")
    ax.set_zlabel("height [m]")
    ax.set_aspect("equal")
    ax.set_title(f"Path in 3D ({_scenario_text(result)})", fontsize=10)
    ax.legend(loc="upper left", fontsize=8)
    return fig


def xy_figure(result: SimResult) -> Figure:
    """The horizontal projection, seen from above (north up, east right), equal aspect."""
    fig = _new_figure((7.0, 6.5))
    ax = fig.add_subplot()
    pts = result.curve.points_m
    pos = result.log["pos_ned_m"]

    (line,) = ax.plot(pos[:, 1], pos[:, 0], label="flown", **_FLOWN_STYLE)
    line.set_gid("flown")
    (line,) = ax.plot(pts[:, 1], pts[:, 0], label="reference f(x, y) = 0", **_REF_STYLE)
    line.set_gid("reference")
    if len(pos):
        ax.plot(pos[0, 1], pos[0, 0], "o", color="tab:green", ms=5, label="start")
    _direction_arrow(ax, result)

    ax.set_xlabel("y east [m]")
    ax.set_ylabel("x north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.set_title(f"XY projection, seen from above ({_scenario_text(result)})", fontsize=10)
    ax.legend(loc="best", fontsize=8)
    return fig


def _direction_arrow(ax: object, result: SimResult) -> None:
    """An arrow on the reference showing the direction of travel."""
    curve = result.curve
    pts = curve.points_m
    if len(pts) < 2:
        return
    p = pts[len(pts) // 8]
    t = curve.tangent(p[None, :], curve.sigma(result.scenario.movement.direction))[0]
    if not np.all(np.isfinite(t)):
        return
    span = float(np.ptp(pts, axis=0).max()) or 1.0
    tip = p + t * 0.08 * span
    ax.annotate(  # type: ignore[attr-defined]
        "", xy=(tip[1], tip[0]), xytext=(p[1], p[0]),
        arrowprops={"arrowstyle": "-|>", "color": "tab:orange", "lw": 1.4},
    )  # fmt: skip


def attitude_figure(result: SimResult) -> Figure:
    """Roll, pitch and yaw over time: reference (dashed) against actual, in degrees."""
    fig = _new_figure((9.0, 7.0))
    axes = fig.subplots(3, 1, sharex=True)
    t = result.log["t_s"]
    actual = frames.euler_from_quat(result.log["q_ned_frd"]) if len(t) else np.zeros((0, 3))
    ref = result.log["euler_ref_rad"].reshape(-1, 3)
    for i, ax in enumerate(axes):
        a = np.unwrap(actual[:, i]) if i == 2 and len(t) else actual[:, i]
        # the reference drawn on the same branch as the actual angle (yaw wraps at +-180 deg)
        r = a - frames.wrap_pi(a - ref[:, i])
        (line,) = ax.plot(t, frames.deg_from_rad(r), label="reference", **_REF_STYLE)
        line.set_gid("reference")
        (line,) = ax.plot(t, frames.deg_from_rad(a), label="actual", **_FLOWN_STYLE)
        line.set_gid("actual")
        ax.set_ylabel(f"{EULER_AXES[i]} [deg]")
        ax.grid(True, alpha=0.3)
    axes[0].set_title(f"Attitude: reference against actual ({_scenario_text(result)})",
                      fontsize=10)  # fmt: skip
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    return fig


def transient_figure(
    t_s: ArrayLike,
    actual: Mapping[str, ArrayLike],
    guaranteed: Mapping[str, ArrayLike],
    *,
    f_unit: str = "m",
) -> Figure:
    """F(t), Z(t) and V(t) of the flight against the guaranteed closed forms, and the gap.

    ``t_s`` are the times of ``actual`` (s); ``actual`` and ``guaranteed`` map ``"F"``, ``"Z"``
    (m) and ``"V"`` (m/s) to series, and ``guaranteed["t_s"]`` gives the closed forms' own time
    base. ``f_unit`` is the unit of f(x, y): metres for distance-like shapes.

    The left column overlays the two; the right one shows simulated - guaranteed (the closed form
    interpolated onto ``t_s``), where the attitude loop's lag and the steady residual show.
    """
    t = np.asarray(t_s, dtype=float)
    t_g = np.asarray(guaranteed["t_s"], dtype=float)
    rows = (
        ("F", "F = f(x, y)", f_unit),
        ("Z", "Z = height - z_ref", "m"),
        ("V", "V = speed - v_ref", "m/s"),
    )
    for key, _, _ in rows:
        for name, series, base in (("actual", actual, t), ("guaranteed", guaranteed, t_g)):
            n = np.shape(series[key])[0] if np.ndim(series[key]) else 0
            if n != len(base):
                raise ValueError(
                    f"{name}[{key!r}]: expected {len(base)} samples to match its time base, got {n}"
                )
    fig = _new_figure((12.0, 7.5))
    axes = fig.subplots(3, 2, sharex=True)
    for (ax, ax_gap), (key, name, unit) in zip(axes, rows, strict=True):
        sim = np.asarray(actual[key], dtype=float)
        law = np.asarray(guaranteed[key], dtype=float)
        ax.axhline(0.0, color="0.6", lw=0.8)
        (line,) = ax.plot(t, sim, label="simulated", **_FLOWN_STYLE)
        line.set_gid("actual")
        (line,) = ax.plot(t_g, law, label="guaranteed (closed form)", **_REF_STYLE)
        line.set_gid("guaranteed")
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(True, alpha=0.3)
        ax_gap.axhline(0.0, color="0.6", lw=0.8)
        gap = sim - np.interp(t, t_g, law) if len(t_g) else np.full(len(t), np.nan)
        (line,) = ax_gap.plot(t, gap, color="tab:red", lw=1.1)
        line.set_gid("gap")
        ax_gap.set_ylabel(f"{key} simulated - guaranteed [{unit}]")
        ax_gap.grid(True, alpha=0.3)
    axes[0, 0].set_title("Deviations against their guaranteed transients", fontsize=10)
    axes[0, 1].set_title("Gap to the guarantee (attitude loop, limits, sampling)", fontsize=10)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    return fig


def transient_series(result: SimResult) -> dict[str, np.ndarray]:
    """The flown F, Z, V at the log samples: ``{"t_s", "F", "Z", "V"}``.

    F = f(north, east); Z = height - z_ref(x, y) (m); V = tangential speed - v_ref(x, y) (m/s),
    as in :mod:`quadtune.core.metrics`.
    """
    log = result.log
    pos = log["pos_ned_m"].reshape(-1, 3)
    err = tracking_errors(
        log["t_s"], pos, log["vel_ned_m_s"], result.curve, result.scenario.movement
    )
    return {
        "t_s": np.asarray(log["t_s"], dtype=float),
        "F": result.curve.value(pos[:, 0], pos[:, 1]),
        "Z": err.alt_err_m,
        "V": err.speed_err_m_s,
    }


def unit_of_f(trajectory: Trajectory) -> str:
    """The unit of f(x, y) for a configured shape."""
    if trajectory.shape == "expression":
        return "f units"
    if trajectory.shape == "circle" and trajectory.form == "squared":
        return "m²"
    return "m"


def save_all(
    result: SimResult,
    closed_forms: Mapping[str, Any],
    out_dir: Path | str,
    actual: Mapping[str, ArrayLike] | None = None,
) -> list[Path]:
    """Write the four figures as PNGs into ``out_dir``; returns the paths written.

    ``closed_forms`` is ``{"t_s", "F", "Z", "V"}`` of the guaranteed transients, or a mapping
    ``{"guaranteed": {...}, "actual": {...}}`` that also carries the flown series. The flown
    series default to :func:`transient_series` of the result.
    """
    if "guaranteed" in closed_forms:
        guaranteed = closed_forms["guaranteed"]
        actual = actual if actual is not None else closed_forms.get("actual")
    else:
        guaranteed = closed_forms
    if actual is None:
        actual = transient_series(result)
    t_s = actual["t_s"] if "t_s" in actual else result.log["t_s"]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures = {
        "path_3d": path_3d_figure(result),
        "path_xy": xy_figure(result),
        "attitude": attitude_figure(result),
        "transients": transient_figure(
            t_s, actual, guaranteed, f_unit=unit_of_f(result.scenario.trajectory)
        ),
    }
    paths = []
    for key, fig in figures.items():
        path = out / FILENAMES[key]
        fig.savefig(path, dpi=120)
        paths.append(path)
    return paths


def save_run(run: SimulationOutput) -> list[Path]:
    """The figures of a ``simulate`` run, next to its ULog; none for a run of one sample."""
    from quadtune.sim.metrics import deviations, guaranteed

    result = run.sim
    if len(result.log["t_s"]) <= 1:
        return []
    actual = deviations(result)
    closed = {"actual": actual, "guaranteed": guaranteed(result, actual["t_s"])}
    return save_all(result, closed, run.out_dir)
