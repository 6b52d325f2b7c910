"""``quadtune design`` as JSON and terminal text (docs/commands/design.md: every key)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from rich.console import RenderableType
from rich.table import Table

from quadtune.commands.design import DesignResult, OffboardDesign, RegionEnvelope
from quadtune.core.design import Budget, DesignRules
from quadtune.core.numbers import finite_or_none
from quadtune.core.offboard_loop import Margins


def _budget_json(b: Budget) -> dict[str, Any]:
    return {
        "value": b.value,
        "limit": b.limit,
        "unit": b.unit,
        "ratio": b.ratio,
        "where_m": list(b.where_m),
    }


def _region_json(r: RegionEnvelope) -> dict[str, Any]:
    return {
        "region": r.region,
        "v_ref_m_s": r.v_ref_m_s,
        "feasible": r.feasible,
        "max_speed_m_s": finite_or_none(r.max_speed_m_s),
        "binding_constraint": r.binding_constraint,
        "budgets": {k: _budget_json(b) for k, b in r.budgets.items()},
    }


def design_json(r: DesignResult) -> dict[str, Any]:
    """The ``--json`` document."""
    lim = r.pole_limits
    return {
        "config": str(r.config),
        "feasible": r.feasible,
        "refusal": r.refusal,
        "max_speed_m_s": finite_or_none(r.max_speed_m_s),
        "binding_constraint": r.binding_constraint,
        "gains": dataclasses.asdict(r.gains),
        "controller": {"ref_derivatives": "analytic", "position_delay_s": r.position_delay_s},
        "settle_time_s": r.settle_time_s,
        "min_settle_time_s": r.min_settle_time_s,
        "attitude_pole_1_s": r.attitude_pole_1_s,
        "position_pole_1_s": r.position_pole_1_s,
        "pole_limits_1_s": {
            "motors": finite_or_none(lim.motors_1_s),
            "control_rate": lim.control_rate_1_s,
            "attitude_sensor": lim.attitude_sensor_1_s,
            "inner_loop": finite_or_none(lim.inner_loop_1_s),
        },
        "torque_noise_std_nm": list(r.torque_noise_std_nm),
        "regions": [_region_json(x) for x in r.regions],
        "predicted": r.predicted,
        "verify": r.verify,
        "optimize": r.optimize,
        "offboard": None if r.offboard is None else offboard_json(r.offboard),
        "written": None
        if r.written is None
        else {
            "path": str(r.written.path),
            "backup": str(r.written.backup_path),
            "changes": [{"key": c.keypath, "old": c.old, "new": c.new} for c in r.written.changes],
        },
    }


def _margins_json(m: Margins) -> dict[str, Any]:
    return {
        "stable": m.stable,
        "phase_margin_deg": finite_or_none(m.phase_margin_deg),
        "crossover_hz": m.crossover_hz,
        "peak_sensitivity": finite_or_none(m.peak_sensitivity),
        "peak_hz": m.peak_hz,
    }


def offboard_json(o: OffboardDesign) -> dict[str, Any]:
    """The ``offboard`` object: the loop through PX4 fly was designed for."""
    c = o.compensation
    return {
        "attitude_time_constant_s": o.inner.time_constant_s,
        "dead_time_s": o.inner.dead_time_s,
        "attitude_source": o.inner_source,
        "lead_s": c.lead_s,
        "lead_filter_s": c.lead_filter_s,
        "lag_s": c.lag_s,
        "ki_f": c.ki_f,
        "velocity_blend_s": c.velocity_blend_s,
        "fastest_pole_1_s": o.fastest_pole_1_s,
        "margins": _margins_json(o.margins),
        "config_pole_1_s": o.config_pole_1_s,
        "config_margins": _margins_json(o.config_margins),
        "estimator": o.estimator,
        "estimate_floor_m": finite_or_none(o.estimate_floor_m),
        "config_estimate_floor_m": finite_or_none(o.config_estimate_floor_m),
        "truth_floor_m": finite_or_none(o.truth_floor_m),
        "config_truth_floor_m": finite_or_none(o.config_truth_floor_m),
        "law_error_m": o.law_error_m,
        "estimator_offset_m": o.estimator_offset_m,
        "floor_set_by": o.floor_set_by,
    }


def _offboard_lines(r: DesignResult) -> list[str]:
    o = r.offboard
    if o is None:
        return []
    c, m, mc = o.compensation, o.margins, o.config_margins
    return [
        f"flown through PX4 (fly): attitude loop {o.inner.time_constant_s:.3g} s + dead time "
        f"{o.inner.dead_time_s:.3g} s ({o.inner_source}, with the position's age); lead "
        f"{c.lead_s:g} s, prediction {c.lag_s:g} s, ki_f {c.ki_f:g}, velocity blend "
        f"{c.velocity_blend_s:g} s",
        f"path loop at {r.position_pole_1_s:.3g}/s: phase margin {m.phase_margin_deg:.0f} deg, "
        f"crossover {m.crossover_hz:.2f} Hz, sensitivity peak {m.peak_sensitivity:.2f} at "
        f"{m.peak_hz:.2f} Hz; at the config's k_f {o.config_pole_1_s:.3g}/s: "
        + (
            f"{mc.phase_margin_deg:.0f} deg, peak {mc.peak_sensitivity:.2f} at {mc.peak_hz:.2f} Hz"
            if mc.stable
            else f"unstable (it would ring at about {mc.peak_hz:.2f} Hz)"
        ),
        f"floor: the {o.estimator} estimate's own error leaves {o.estimate_floor_m:.3f} m RMS "
        f"across the path by the estimate and {o.truth_floor_m:.3f} m by the truth in its frame "
        f"({o.config_estimate_floor_m:.3f} / {o.config_truth_floor_m:.3f} m at the config's k_f); "
        f"the law's own steady error is {o.law_error_m:.2g} m: the {o.floor_set_by}, not the "
        f"{'law' if o.floor_set_by == 'estimate' else 'estimate'}, sets the floor (a truth in "
        f"another frame adds the estimator's origin offset, about {o.estimator_offset_m:g} m)",
    ]


def _reasons(r: DesignResult) -> list[str]:
    lim = r.pole_limits
    name, value = lim.binding()
    return [
        f"attitude poles k = alpha = {r.attitude_pole_1_s:.3g}/s: the {name} bound "
        f"({value:.3g}/s; motors {lim.motors_1_s:.3g}, control rate {lim.control_rate_1_s:.3g}, "
        f"attitude sensor {lim.attitude_sensor_1_s:.3g}"
        + (
            f", inner loop 1 / PX4's attitude lag {lim.inner_loop_1_s:.3g})"
            if math.isfinite(lim.inner_loop_1_s)
            else ")"
        ),
        f"position poles k = alpha = {r.position_pole_1_s:.3g}/s: settle time "
        f"{r.settle_time_s:.3g} s (fastest allowed {r.min_settle_time_s:.3g} s by the "
        + (
            "time-scale separation)"
            if r.offboard is None
            else f"path loop's {DesignRules().phase_margin_deg:g} deg phase margin through PX4)"
        ),
        f"ref_derivatives: analytic; position_delay_s {r.position_delay_s:.3g} s "
        "(the position sensor's delay plus half its period)",
        *_offboard_lines(r),
    ]


def _envelope_table(r: DesignResult) -> Table:
    t = Table(title="budgets at v_ref along the path (ratio <= 1 is feasible)")
    for col in ("region", "v_ref m/s", "tilt", "thrust", "torque", "tracking", "max speed m/s"):
        t.add_column(col, justify="left" if col == "region" else "right")
    for x in r.regions:
        b = x.budgets
        t.add_row(
            x.region,
            f"{x.v_ref_m_s:.3g}",
            *(f"{b[k].ratio:.3f}" for k in ("tilt", "thrust", "torque", "tracking")),
            _speed(x.max_speed_m_s, x.binding_constraint),
        )
    return t


def _verify_table(v: dict[str, Any]) -> Table:
    w = v["steady_window_s"]
    span = "never reached" if w is None else f"{w[0]:g}-{w[1]:g} s"
    t = Table(title=f"verify: predicted against simulated (steady window {span})")
    for col in ("quantity", "predicted", "simulated"):
        t.add_column(col, justify="left" if col == "quantity" else "right")
    for key in ("rms_xy_m", "peak_tilt_deg", "settle_time_s", "tilt_limit_s", "motors_saturated_s"):
        pred, sim = v[key]["predicted"], v[key]["simulated"]
        t.add_row(key, _num(pred), _num(sim))
    return t


def _speed(v: float, binding: str) -> str:
    if math.isinf(v):
        return "unbounded (no budget binds)"
    return f"{v:.3f} m/s ({binding} binds)"


def _num(x: object) -> str:
    return "n/a" if x is None else f"{x:.4g}" if isinstance(x, float) else str(x)


def design_renderables(r: DesignResult) -> list[RenderableType]:
    """Reasons, gains, budgets, envelope, and the verification when there is one."""
    out: list[RenderableType] = list(_reasons(r))
    g = Table(title="gains (1/s)")
    for col in ("k_f", "alpha_f", "k_z", "alpha_z", "alpha_v", "k_att", "alpha_att"):
        g.add_column(col, justify="right")
    gg = r.gains
    g.add_row(*(f"{v:.4g}" for v in (gg.k_f, gg.alpha_f, gg.k_z, gg.alpha_z, gg.alpha_v,
                                       gg.k_roll, gg.alpha_roll)))  # fmt: skip
    out += [g, _envelope_table(r)]
    out.append(f"speed envelope for the whole path: {_speed(r.max_speed_m_s, r.max_speed_binding)}")
    if r.optimize is not None:
        o = r.optimize
        out.append(
            f"optimize: {o['evaluations']} flights of {o['flight_s']:g} s, cost "
            f"{o['cost_start']:.4g} -> {o['cost_best']:.4g}"
        )
    if r.verify is not None:
        out.append(_verify_table(r.verify))
        ok = "within" if r.verify["within_tolerance"] else "NOT within"
        out.append(f"verify: the simulated flight is {ok} the tolerance and saturation-free rule")
    return out  # a refusal is the CLI's ``error:`` line


def written_lines(r: DesignResult) -> list[str]:
    """``key: old -> new`` per stored value, then the backup."""
    if r.written is None:
        return []
    w = r.written
    lines = [f"{w.path}: design written"]
    lines += [f"  {c.keypath}: {c.old} -> {c.new}" for c in w.changes]
    lines.append(f"  backup of the previous file: {w.backup_path}")
    return lines
