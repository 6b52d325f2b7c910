"""``metrics.json`` of a simulation, computed from the samples the ULog holds.

Every tracking metric is computed from the logged ``vehicle_local_position`` samples as stored
(float32, read back as float64), so ``quadtune analyze --config`` on the written ULog over the
same window reproduces them exactly. Definitions are in docs/commands/simulate.md ("Metrics").
"""

from __future__ import annotations

import math
import typing
from collections.abc import Callable
from typing import Any

import numpy as np

from quadtune.core import transient
from quadtune.core.metrics import TrackingErrors, rms, tracking_errors
from quadtune.core.mixer import com_torque_frd_nm
from quadtune.core.numbers import finite_or_none, finite_tree
from quadtune.core.params import G_M_S2, Scenario
from quadtune.core.trajectory import Curve
from quadtune.core.transient import SETTLE_FLOOR, SETTLE_FRACTION, settle_times
from quadtune.sim.plant import true_mass_kg
from quadtune.sim.simulate import SimResult, simulate

__all__ = ["SETTLE_FLOOR", "SETTLE_FRACTION", "settle_times", "compute_metrics", "guaranteed"]


def logged_float32(a: np.ndarray) -> np.ndarray:
    """Values as the ULog stores them (float32), back in float64."""
    return np.asarray(a).astype(np.float32).astype(np.float64)


def tracking(result: SimResult) -> TrackingErrors:
    """Tracking errors at every logged sample, from the float32-rounded log values."""
    log = result.log
    return tracking_errors(
        log["t_s"],
        logged_float32(log["pos_ned_m"]),
        logged_float32(log["vel_ned_m_s"]),
        result.curve,
        result.scenario.movement,
    )


def deviations(result: SimResult, err: TrackingErrors | None = None) -> dict[str, np.ndarray]:
    """Actual F = f(x, y), Z = height - z_ref and V = tangential speed - v_ref over time
    (``err``: the run's :func:`tracking`, if already computed)."""
    log = result.log
    err = tracking(result) if err is None else err
    pos = logged_float32(log["pos_ned_m"])
    return {
        "t_s": log["t_s"],
        "F": result.curve.value(pos[:, 0], pos[:, 1]),
        "Z": err.alt_err_m,
        "V": err.speed_err_m_s,
    }


def guaranteed(result: SimResult, t_s: np.ndarray) -> dict[str, np.ndarray]:
    """The closed-form F, Z, V (docs/control-law.md section 5) from the initial state."""
    return guaranteed_series(
        result.scenario, result.curve, result.initial.pos_ned_m, result.initial.vel_ned_m_s, t_s
    )


def guaranteed_series(
    s: Scenario,
    curve: Curve,
    p0: tuple[float, float, float],
    v0: tuple[float, float, float],
    t_s: np.ndarray,
) -> dict[str, np.ndarray]:
    """The closed-form F, Z, V of scenario ``s`` from position p0 and velocity v0 (NED)."""
    g = s.gains
    f, fx, fy = curve.eval_s(p0[0], p0[1])[:3]
    z_ref, v_ref = s.movement.z_ref_m, s.movement.v_ref_m_s
    tangent = curve.tangent(np.array([p0[:2]]), curve.sigma(s.movement.direction))[0]
    return {
        "t_s": t_s,
        "F": transient.second_order(t_s, f, fx * v0[0] + fy * v0[1], g.k_f, g.alpha_f),
        "Z": transient.second_order(t_s, -p0[2] - z_ref, -v0[2], g.k_z, g.alpha_z),
        "V": transient.first_order(t_s, float(tangent @ np.array(v0[:2])) - v_ref, g.alpha_v),
    }


def _time(t_s: float) -> float | None:
    """A sample time in whole microseconds, as the log stores it (``3.76``, not
    ``3.7600000000000002``); None when not finite (never settled)."""
    v = finite_or_none(t_s)
    return None if v is None else round(v, 6)


def fly(
    scenario: Scenario, progress: Callable[[float], None] | None = None
) -> tuple[SimResult, dict[str, Any]]:
    """Fly the scenario and compute its metrics.json mapping, in memory (no files)."""
    result = simulate(scenario, progress)
    return result, compute_metrics(result, scenario.controller.type)


def compute_metrics(result: SimResult, controller_name: str) -> dict[str, Any]:
    """The metrics.json mapping."""
    s = result.scenario
    log = result.log
    t = log["t_s"]
    duration = float(t[-1]) if len(t) else 0.0
    fine_t = np.linspace(0.0, s.simulation.duration_s, int(s.simulation.duration_s * 1000) + 1)
    g_settle = settle_times(guaranteed(result, fine_t))
    err = tracking(result)
    actual = deviations(result, err)
    m_settle = settle_times(actual) if len(t) else {"max": float("nan")}
    closed = guaranteed(result, t)
    gap = {k: float(np.max(np.abs(actual[k] - closed[k]))) if len(t) else None for k in "FZV"}
    t0, t1 = steady_window(result, g_settle["max"])
    sel = (t >= t0) & (t <= t1)
    com = s.disturbances.com_offset_frd_m
    weight = true_mass_kg(s) * G_M_S2
    lim = result.limits
    doc = {
        "model": s.simulation.model,
        "controller": controller_name,
        "control_rate_hz": s.simulation.control_rate_hz,
        "duration_s": duration,
        "duration_planned_s": s.simulation.duration_s,
        "diverged": result.diverged,
        "steady_start_s": t0,
        "steady_window_s": [t0, t1] if t0 <= t1 else None,  # None: stopped before t0
        "n_samples": int(sel.sum()),
        "rms_xy_m": finite_or_none(rms(err.cross_track_m[sel])),
        "max_xy_m": float(np.max(err.cross_track_m[sel])) if sel.any() else None,
        "rms_z_m": finite_or_none(rms(err.alt_err_m[sel])),
        "rms_speed_m_s": finite_or_none(rms(err.speed_err_m_s[sel])),
        "settle_time_s": _time(m_settle["max"]),
        "settle_time_guaranteed_s": _time(g_settle["max"]),
        "settle_times_s": {k: _time(v) for k, v in m_settle.items() if k != "max"},
        "settle_times_guaranteed_s": {k: _time(v) for k, v in g_settle.items() if k != "max"},
        "transient_gap_max": gap,
        "saturation": {
            "tilt": lim["tilt"],
            "thrust": lim["thrust"],
            "vertical": lim["vertical"],
            "motors": result.motor_saturation,
        },
        "disturbance_torque_nm": [c + 0.0 for c in com_torque_frd_nm(com, weight)],
        "sim_wall_s": result.sim_wall_s,
    }
    return typing.cast(dict[str, Any], finite_tree(doc))  # JSON has no NaN: null instead


def steady_window(result: SimResult, guaranteed_settle_s: float) -> tuple[float, float]:
    """[t0, t1] (s): from simulation.steady_start_s, else the guaranteed settle time capped at
    half the run, to the last logged sample."""
    t = result.log["t_s"]
    t1 = float(t[-1]) if len(t) else 0.0
    return steady_start_s(result.scenario, guaranteed_settle_s), t1


def steady_start_s(s: Scenario, guaranteed_settle_s: float) -> float:
    """Start of the steady window (s): simulation.steady_start_s, else the guaranteed settle
    time capped at half the run, rounded up to 0.1 s."""
    start = s.simulation.steady_start_s
    if start is None:
        cap = s.simulation.duration_s / 2.0
        start = min(guaranteed_settle_s, cap) if math.isfinite(guaranteed_settle_s) else cap
        start = math.ceil(start * 10.0) / 10.0  # a round number the user can retype
    return float(start)
