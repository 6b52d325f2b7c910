"""``quadtune design``: gains and limits from a settle time and a speed, with the speed envelope.

The rules and budgets are :mod:`quadtune.core.design`'s; here scipy finds the roots (the settle
time's pole from the closed form, the largest feasible speed of every region), the simulator
verifies the result (``verify``), and ``scipy.optimize`` refines the poles over a short simulated
flight within the budgets (``optimize``). docs/commands/design.md defines every key.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadtune.config import load_config
from quadtune.configedit import WriteSummary, write_values
from quadtune.core import design as D
from quadtune.core import offboard_loop as OL
from quadtune.core import transient
from quadtune.core.errors import ConfigError
from quadtune.core.params import Gains, Scenario
from quadtune.core.trajectory import Curve, build_curve
from quadtune.resources import scenario_path

__all__ = ["DesignOptions", "DesignResult", "RegionEnvelope", "run_design", "design_settings"]

GAIN_DECIMALS = 4


@dataclass(frozen=True)
class DesignOptions:
    """What the user asks for."""

    settle_time_s: float | None = None  # None: the fastest the time-scale separation allows
    speed_m_s: float | None = None  # None: the config's movement.v_ref_m_s
    verify: bool = False
    optimize: bool = False
    optimize_evaluations: int = 16  # simulated flights the refinement may spend
    write_path: Path | None = None
    rules: D.DesignRules = D.DesignRules()
    offboard: bool = False  # design for fly (also when offboard.attitude_time_constant_s is set)
    estimator: str = "ekf2"  # the estimator error model of the floor (sim/px4/estimator.MODELS)


@dataclass(frozen=True)
class RegionEnvelope:
    """The speed envelope of one part of the path (the default speed, or one region)."""

    region: str
    v_ref_m_s: float
    max_speed_m_s: float
    binding_constraint: str
    budgets: dict[str, D.Budget]

    @property
    def feasible(self) -> bool:
        return all(b.ratio <= 1.0 for b in self.budgets.values())


@dataclass(frozen=True)
class DesignResult:
    """Everything ``design`` reports (docs/commands/design.md defines each key)."""

    config: Path
    feasible: bool
    refusal: str | None
    binding_constraint: str
    max_speed_m_s: float
    max_speed_binding: str  # the budget that binds at max_speed_m_s, refused or not
    gains: Gains
    position_delay_s: float
    settle_time_s: float
    min_settle_time_s: float
    attitude_pole_1_s: float
    position_pole_1_s: float
    pole_limits: D.PoleLimits
    regions: tuple[RegionEnvelope, ...]
    torque_noise_std_nm: tuple[float, float, float]
    predicted: dict[str, float]
    verify: dict[str, Any] | None = None
    optimize: dict[str, Any] | None = None
    written: WriteSummary | None = None
    offboard: OffboardDesign | None = None


@dataclass(frozen=True)
class OffboardDesign:
    """The path loop as fly flies it through PX4 (:mod:`quadtune.core.offboard_loop`): the
    inner loop and fly's compensation it was designed with, its margins at the chosen pole and
    at the config's own ``gains.k_f``, and the estimate's floor there."""

    inner: OL.InnerLoop
    inner_source: str
    compensation: OL.Compensation
    fastest_pole_1_s: float  # the fastest double pole with rules.phase_margin_deg
    margins: OL.Margins  # at the designed pole
    config_pole_1_s: float  # the config's k_f (as flown)
    config_margins: OL.Margins
    estimator: str
    estimate_floor_m: float  # at the designed pole (RMS across the path, by the estimate)
    config_estimate_floor_m: float
    truth_floor_m: float  # the same by the truth, in the estimator's frame
    config_truth_floor_m: float
    law_error_m: float  # the law's own steady error at v_ref (the tracking budget's lag part)
    estimator_offset_m: float  # the estimator model's take-off offset from the truth

    @property
    def floor_set_by(self) -> str:
        """``estimate`` when the estimator's error is larger than the law's own, else ``law``."""
        return "estimate" if self.estimate_floor_m > self.law_error_m else "law"


def settle_pole(settle_time_s: float, fraction: float) -> float:
    """The double pole p (1/s) whose closed form from rest, (1 + p t) e^{-p t}, reaches
    ``fraction`` at ``settle_time_s`` (scipy's brentq on :func:`transient.second_order`)."""
    from scipy.optimize import brentq

    def gap(p: float) -> float:
        return float(transient.second_order(settle_time_s, 1.0, 0.0, p, p)) - fraction

    return float(brentq(gap, 1e-6, 1e4, xtol=1e-12))


def _speed_pole(settle_time_s: float, fraction: float) -> float:
    return math.log(1.0 / fraction) / settle_time_s


def _budgets_at(ctx: _Context, gains: Gains, mask: np.ndarray, v_m_s: float) -> dict[str, D.Budget]:
    samples = D.PathSamples(
        ctx.samples.points_m[mask], ctx.samples.kappa_1_m[mask], ctx.samples.region[mask]
    )
    v = np.full(int(mask.sum()), v_m_s)
    return D.budgets(ctx.scenario, ctx.curve, gains, samples, v, ctx.rules, ctx.delay_s)


def _worst(b: dict[str, D.Budget]) -> D.Budget:
    return max(b.values(), key=lambda x: x.ratio)


def max_speed(ctx: _Context, gains: Gains, mask: np.ndarray) -> tuple[float, str]:
    """The largest speed (m/s) at which every budget holds on the masked samples, and the
    constraint that binds there: a scan for the first crossing, then brentq. ``(inf, "none")``
    when nothing binds up to twice the speed the tilt alone allows (a straight path, or a speed
    the law adapts to the curvature)."""
    from scipy.optimize import brentq

    def excess(v: float) -> float:
        return _worst(_budgets_at(ctx, gains, mask, v)).ratio - 1.0

    kmax = float(np.max(ctx.samples.kappa_1_m[mask]))
    v_tilt = math.sqrt(ctx.tilt_limit / kmax) if kmax > 0 else 50.0
    grid = np.linspace(0.0, 2.0 * max(v_tilt, 0.5), 13)[1:]
    lo = 0.0
    for v in grid:
        if excess(float(v)) > 0.0:
            root = float(brentq(excess, lo, float(v), xtol=2e-4)) if lo > 0 else 0.0
            if root > 0 and excess(root) > 0.0:
                root = max(root - 2e-4, lo)  # the feasible side of the bracket
            binding = _worst(_budgets_at(ctx, gains, mask, root + 4e-4)).name
            return root, binding
        lo = float(v)
    return math.inf, "none"  # no budget binds up to twice the tilt-bound speed


@dataclass(frozen=True)
class _Context:
    scenario: Scenario
    curve: Curve
    samples: D.PathSamples
    rules: D.DesignRules
    delay_s: float
    tilt_limit: float


def _context(scenario: Scenario, rules: D.DesignRules) -> _Context:
    curve = build_curve(scenario.trajectory, scenario.initial.pos_ned_m[:2])
    tilt = rules.tilt_margin * 9.80665 * math.tan(math.radians(scenario.controller.tilt_max_deg))
    return _Context(
        scenario,
        curve,
        D.path_samples(curve, scenario, 160),
        rules,
        D.position_delay_s(scenario),
        tilt,
    )


def _envelopes(ctx: _Context, gains: Gains) -> tuple[RegionEnvelope, ...]:
    out = []
    region = ctx.samples.region
    for i, (name, v_ref) in enumerate(D.region_speeds(ctx.scenario)):
        idx = -1 if i == 0 else int(name[len("regions[") : -1])
        mask = region == idx
        if not mask.any():
            continue
        v_max, binding = max_speed(ctx, gains, mask)
        out.append(
            RegionEnvelope(name, v_ref, v_max, binding, _budgets_at(ctx, gains, mask, v_ref))
        )
    return tuple(out)


def design_scenario(config: Path, overrides: Sequence[str], opts: DesignOptions) -> Scenario:
    """The config with ``--set`` and ``--speed`` applied (the scenario the design is for)."""
    over = list(overrides)
    if opts.speed_m_s is not None:
        over.append(f"movement.v_ref_m_s={opts.speed_m_s!r}")
    return load_config(config, over)


def _poles(
    scenario: Scenario, opts: DesignOptions, p_pos_offboard: float | None = None
) -> tuple[float, float, float, float, str | None]:
    """(attitude pole, position pole, settle time, min settle time, refusal or None).

    Flown through PX4 (``p_pos_offboard``), the position pole is bounded by the path loop's
    phase margin through PX4's attitude loop instead of the time-scale separation."""
    rules = opts.rules
    _, p_att = D.pole_limits(scenario, rules).binding()
    p_pos_max = p_att / rules.separation if p_pos_offboard is None else p_pos_offboard
    x = settle_pole(1.0, rules.settle_fraction)  # p t is what the closed form fixes
    if not p_pos_max > 0.0:
        return (
            p_att,
            0.0,
            math.inf,
            math.inf,
            (
                f"no position pole keeps a {rules.phase_margin_deg:g} deg phase margin through "
                "PX4's attitude loop with fly's lead and prediction (offboard.*)"
            ),
        )
    min_settle = x / p_pos_max
    settle = min_settle if opts.settle_time_s is None else opts.settle_time_s
    refusal = None
    if settle < min_settle * (1 - 1e-9):
        refusal = (
            f"--settle-time {settle:g} s is faster than the "
            f"{'time-scale separation' if p_pos_offboard is None else 'phase margin'} allows: "
            f"the smallest feasible settle time is {min_settle:.3f} s"
        )
    p_pos = min(x / settle, p_pos_max)
    return p_att, p_pos, settle, min_settle, refusal


def design_settings(
    gains: Gains, position_delay_s: float, speed_m_s: float | None
) -> dict[str, Any]:
    """The config keys the design sets (what ``--write`` stores and ``--verify`` flies)."""
    g = dataclasses.asdict(gains)
    out: dict[str, Any] = {f"gains.{k}": round(v, GAIN_DECIMALS) for k, v in g.items()}
    out["controller.ref_derivatives"] = "analytic"
    out["controller.position_delay_s"] = round(position_delay_s, GAIN_DECIMALS)
    if speed_m_s is not None:
        out["movement.v_ref_m_s"] = speed_m_s
    return out


def _as_overrides(settings: dict[str, Any]) -> list[str]:
    return [f"{k}={v!r}" if not isinstance(v, str) else f"{k}={v}" for k, v in settings.items()]


def _check_write_path(path: Path) -> None:
    import os

    if not path.is_file():
        raise ConfigError(f"{path}: config file not found; --write needs an existing config")
    if not os.access(path, os.W_OK) or not os.access(path.parent, os.W_OK):
        raise ConfigError(f"{path}: not writable (the config and its directory, for the backup)")


def _gains(p_att: float, p_pos: float, rules: D.DesignRules) -> Gains:
    """Double poles for attitude and path/altitude; the speed pole for the same settle time."""
    settle = settle_pole(1.0, rules.settle_fraction) / p_pos
    return D.gains_from_poles(p_att, p_pos, _speed_pole(settle, rules.settle_fraction))


def _assess(
    config: Path, scenario: Scenario, opts: DesignOptions, p_att: float, p_pos: float
) -> tuple[Gains, _Context, tuple[RegionEnvelope, ...], float, str]:
    """Gains from the poles, the budgets of every region and the uniform-speed envelope."""
    gains = _gains(p_att, p_pos, opts.rules)
    ctx = _context(scenario, opts.rules)
    regions = _envelopes(ctx, gains)
    if len(regions) == 1 and bool(np.all(ctx.samples.region == -1)):
        return gains, ctx, regions, regions[0].max_speed_m_s, regions[0].binding_constraint
    v_max, binding = max_speed(ctx, gains, np.ones(len(ctx.samples.region), dtype=bool))
    return gains, ctx, regions, v_max, binding


def _refusal(regions: tuple[RegionEnvelope, ...]) -> tuple[str, str] | None:
    for r in regions:
        if not r.feasible:
            b = _worst(r.budgets)
            return (
                f"{r.region} v_ref {r.v_ref_m_s:g} m/s breaks the {b.name} budget "
                f"({b.value:.4g} {b.unit} > {b.limit:.4g} at x={b.where_m[0]:.3f}, "
                f"y={b.where_m[1]:.3f} m); the largest feasible speed there is "
                f"{r.max_speed_m_s:.3f} m/s ({r.binding_constraint} binds)",
                b.name,
            )
    return None


def run_design(
    config: Path,
    overrides: Sequence[str] = (),
    opts: DesignOptions = DesignOptions(),
    before_compile: Callable[[], None] | None = None,
) -> DesignResult:
    """Design gains for ``config`` (see :class:`DesignOptions`); never raises for an
    infeasible request: the result says so (``feasible``, ``refusal``).

    ``before_compile`` runs once the inputs are checked, before ``verify`` or ``optimize``
    first simulates (the CLI's "compiling" note).
    """
    config = scenario_path(Path(config))
    _check_estimator(opts.estimator)
    if opts.write_path is not None:
        _check_write_path(opts.write_path)
    scenario = design_scenario(config, overrides, opts)
    if scenario.controller.type != "structural":
        raise ConfigError(
            f"{config}: controller.type: design tunes the structural law, expected 'structural', "
            f"got {scenario.controller.type!r}"
        )
    if before_compile is not None and (opts.verify or opts.optimize):
        before_compile()
    off = _offboard_inputs(scenario, opts)
    p_off = None if off is None else OL.fastest_pole(*off[:2], opts.rules.phase_margin_deg, 50.0)
    p_att, p_pos, settle, min_settle, refusal = _poles(scenario, opts, p_off)
    gains, ctx, regions, v_max, binding = _assess(config, scenario, opts, p_att, p_pos)
    optimized = None
    if opts.optimize and refusal is None and _refusal(regions) is None:
        optimized = _optimize(config, overrides, opts, scenario, p_att, p_pos)
        p_att, p_pos = optimized["attitude_pole_1_s"], optimized["position_pole_1_s"]
        gains, ctx, regions, v_max, binding = _assess(config, scenario, opts, p_att, p_pos)
        settle = settle_pole(1.0, opts.rules.settle_fraction) / p_pos
    bad = _refusal(regions)
    envelope_binding = binding
    if refusal is not None:
        binding = "time_scale_separation"
    elif bad is not None:
        refusal, binding = bad
    result = DesignResult(
        config=config,
        feasible=refusal is None,
        refusal=refusal,
        binding_constraint=binding,
        max_speed_m_s=v_max,
        max_speed_binding=envelope_binding,
        gains=gains,
        position_delay_s=ctx.delay_s,
        settle_time_s=settle,
        min_settle_time_s=min_settle,
        attitude_pole_1_s=p_att,
        position_pole_1_s=p_pos,
        pole_limits=D.pole_limits(scenario, opts.rules),
        regions=regions,
        torque_noise_std_nm=D.torque_noise_std_nm(scenario, gains),
        predicted=_predicted(ctx, gains, regions, settle),
        optimize=optimized,
        offboard=None if off is None else _offboard(off, opts, p_pos, scenario, regions),
    )
    return _finish(result, config, overrides, opts)


def _check_estimator(name: str) -> None:
    from quadtune.sim.px4.estimator import MODELS

    if name not in MODELS:
        raise ConfigError(f"--estimator {name!r}: expected one of {', '.join(MODELS)}")


def _offboard_inputs(
    scenario: Scenario, opts: DesignOptions
) -> tuple[OL.InnerLoop, OL.Compensation, str] | None:
    """PX4's attitude loop and fly's compensation, when the design is for fly (else None)."""
    o = scenario.offboard
    if not opts.offboard and o.attitude_time_constant_s is None:
        return None
    px4 = scenario.sitl.px4
    if o.attitude_time_constant_s is not None:
        tau, source = o.attitude_time_constant_s, "offboard.attitude_time_constant_s"
    else:
        tau = 2.0 / (px4.MC_ROLL_P + px4.MC_PITCH_P)
        source = "1 / MC_ROLL_P, MC_PITCH_P of sitl.px4"
    inner = OL.InnerLoop(tau, o.attitude_dead_time_s + D.position_delay_s(scenario))
    lag = o.lag_s if o.lag_s is not None else tau  # fly's own default: 1 / MC_ROLL_P
    comp = OL.Compensation(o.lead_s, o.lead_filter_s, lag, o.ki_f, o.velocity_blend_s)
    return inner, comp, source


def _offboard(
    off: tuple[OL.InnerLoop, OL.Compensation, str],
    opts: DesignOptions,
    p_pos: float,
    scenario: Scenario,
    regions: tuple[RegionEnvelope, ...],
) -> OffboardDesign:
    from quadtune.sim.px4.estimator import MODELS

    inner, comp, source = off
    m = MODELS[opts.estimator]
    err = OL.EstimatorError(m.horiz_wander_m, m.wander_tau_s, m.vel_wander_m_s, m.vel_tau_s)
    p_cfg = scenario.gains.k_f
    return OffboardDesign(
        inner=inner,
        inner_source=source,
        compensation=comp,
        fastest_pole_1_s=OL.fastest_pole(inner, comp, opts.rules.phase_margin_deg, 50.0),
        margins=OL.margins(p_pos, inner, comp),
        config_pole_1_s=p_cfg,
        config_margins=OL.margins(p_cfg, inner, comp),
        estimator=opts.estimator,
        estimate_floor_m=OL.estimate_floor_m(p_pos, inner, comp, err),
        config_estimate_floor_m=OL.estimate_floor_m(p_cfg, inner, comp, err),
        truth_floor_m=OL.truth_floor_m(p_pos, inner, comp, err),
        config_truth_floor_m=OL.truth_floor_m(p_cfg, inner, comp, err),
        law_error_m=max(r.budgets["tracking"].value for r in regions),
        estimator_offset_m=m.takeoff_offset_m,
    )


def _finish(
    result: DesignResult, config: Path, overrides: Sequence[str], opts: DesignOptions
) -> DesignResult:
    if not result.feasible:
        return result
    settings = design_settings(result.gains, result.position_delay_s, opts.speed_m_s)
    if opts.verify:
        result = dataclasses.replace(
            result, verify=_verify(config, overrides, settings, result, opts)
        )
    if opts.write_path is not None:
        written = write_values(opts.write_path, settings, "design")
        result = dataclasses.replace(result, written=written)
    return result


def _predicted(
    ctx: _Context, gains: Gains, regions: tuple[RegionEnvelope, ...], settle: float
) -> dict[str, float]:
    """The design's own numbers for the configured speeds (worst point along the path)."""
    v = D.speeds_per_sample(ctx.scenario, ctx.samples)
    a_lat = float(np.max(v * v * ctx.samples.kappa_1_m))
    track = max(r.budgets["tracking"].value for r in regions)
    tail = _transient_tail_m(ctx, gains)
    return {
        "rms_xy_m": math.hypot(track, tail),
        "rms_xy_steady_m": track,
        "rms_xy_transient_m": tail,
        "peak_tilt_deg": math.degrees(math.atan2(a_lat, 9.80665)),
        "settle_time_s": settle,
        "peak_torque_motor_n": max(r.budgets["torque"].value for r in regions),
    }


def _transient_tail_m(ctx: _Context, gains: Gains) -> float:
    """RMS of the guaranteed F(t) over the steady window as ``simulate`` picks it (the tail of
    the initial transient the window still holds), on the log's sample times."""
    from quadtune.sim.metrics import guaranteed_series, settle_times, steady_start_s

    s = dataclasses.replace(ctx.scenario, gains=gains)
    sim = s.simulation
    p0, v0 = s.initial.pos_ned_m, s.initial.vel_ned_m_s
    fine = np.linspace(0.0, sim.duration_s, int(sim.duration_s * 1000) + 1)
    t0 = steady_start_s(s, settle_times(guaranteed_series(s, ctx.curve, p0, v0, fine))["max"])
    t = np.arange(0.0, sim.duration_s + 1e-9, 1.0 / sim.log_rate_hz)
    t = t[t >= t0]
    f = guaranteed_series(s, ctx.curve, p0, v0, t)["F"] / max(
        math.hypot(*ctx.curve.eval_s(p0[0], p0[1])[1:3]), 1e-12
    )
    return float(np.sqrt(np.mean(f * f))) if len(f) else 0.0


def _steady_saturation(sim: Any, t0: float) -> dict[str, float]:
    """Seconds of tilt limit and of saturated motors from t0 on (from the 50 Hz log)."""
    log = sim.log
    t = log["t_s"]
    sel = t >= t0
    fmax = sim.scenario.vehicle.motor_max_thrust_n
    motors = log["motor_thrust_n"][sel]
    sat = np.any((motors >= fmax - 1e-9) | (motors <= 1e-9), axis=1)
    ref = log["euler_ref_rad"][sel]
    tilt = np.degrees(np.arccos(np.clip(np.cos(ref[:, 0]) * np.cos(ref[:, 1]), -1, 1)))
    at_cap = tilt >= sim.scenario.controller.tilt_max_deg - 1e-6
    dt = 1.0 / sim.scenario.simulation.log_rate_hz
    return {"tilt_limit_s": float(at_cap.sum() * dt), "motors_saturated_s": float(sat.sum() * dt)}


def _fly(config: Path, overrides: Sequence[str], settings: dict[str, Any]) -> tuple[Any, dict]:
    from quadtune.sim.metrics import compute_metrics
    from quadtune.sim.simulate import simulate

    scenario = load_config(config, [*overrides, *_as_overrides(settings)])
    sim = simulate(scenario)
    return sim, compute_metrics(sim, scenario.controller.type)


def _verify(
    config: Path,
    overrides: Sequence[str],
    settings: dict[str, Any],
    result: DesignResult,
    opts: DesignOptions,
) -> dict[str, Any]:
    """Simulate the designed config; predicted against simulated numbers."""

    sim, m = _fly(config, overrides, settings)
    t0 = m["steady_start_s"]
    settled = m["settle_time_s"]  # simulate's measured settle time (core.transient), the same
    q = sim.log["q_ned_frd"][sim.log["t_s"] >= t0]
    tilt = np.degrees(np.arccos(np.clip(1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2), -1, 1)))
    sat = _steady_saturation(sim, t0)
    rms = m["rms_xy_m"]
    ok = (
        m["diverged"] is None
        and rms is not None
        and rms <= opts.rules.tolerance_m
        and sat["tilt_limit_s"] == 0.0
        and sat["motors_saturated_s"] == 0.0
    )
    return {
        "steady_window_s": m["steady_window_s"],
        "rms_xy_m": {"predicted": result.predicted["rms_xy_m"], "simulated": rms},
        "peak_tilt_deg": {
            "predicted": result.predicted["peak_tilt_deg"],
            "simulated": float(tilt.max()) if len(tilt) else None,
        },
        "settle_time_s": {
            "predicted": result.settle_time_s,
            "guaranteed": m["settle_time_guaranteed_s"],
            "simulated": settled,
        },
        "tilt_limit_s": {"predicted": 0.0, "simulated": sat["tilt_limit_s"]},
        "motors_saturated_s": {"predicted": 0.0, "simulated": sat["motors_saturated_s"]},
        "diverged": m["diverged"],
        "within_tolerance": bool(ok),
    }


def _optimize(
    config: Path,
    overrides: Sequence[str],
    opts: DesignOptions,
    scenario: Scenario,
    p_att0: float,
    p_pos0: float,
) -> dict[str, Any]:
    """Nelder-Mead over (attitude pole, position pole) in log space, within the time-scale
    bounds: the steady RMS cross-track of a short flight, plus 1 m per second of saturation in
    the steady window and per unit of budget excess."""
    from scipy.optimize import minimize

    rules = opts.rules
    _, p_att_max = D.pole_limits(scenario, rules).binding()
    duration = min(scenario.simulation.duration_s, 12.0)
    base = [*overrides, f"simulation.duration_s={duration!r}"]
    if opts.speed_m_s is not None:
        base.append(f"movement.v_ref_m_s={opts.speed_m_s!r}")
    ctx = _context(scenario, rules)
    evals: list[tuple[float, float, float]] = []

    def cost(z: np.ndarray) -> float:
        p_att = min(math.exp(z[0]), p_att_max)
        p_pos = min(math.exp(z[1]), p_att / rules.separation)
        gains = _gains(p_att, p_pos, rules)
        v = D.speeds_per_sample(scenario, ctx.samples)
        worst = _worst(D.budgets(scenario, ctx.curve, gains, ctx.samples, v, rules, ctx.delay_s))
        excess = max(0.0, worst.ratio - 1.0)
        sim, m = _fly(config, base, design_settings(gains, ctx.delay_s, None))
        sat = _steady_saturation(sim, m["steady_start_s"])
        rms = m["rms_xy_m"] if m["rms_xy_m"] is not None and m["diverged"] is None else 10.0
        c = rms + sat["tilt_limit_s"] + sat["motors_saturated_s"] + excess
        evals.append((p_att, p_pos, c))
        return c

    z0 = np.log([p_att0, p_pos0])
    res = minimize(
        cost, z0, method="Nelder-Mead", options={"maxfev": opts.optimize_evaluations, "xatol": 0.02}
    )
    best = min(evals, key=lambda e: e[2])
    start = evals[0]
    return {
        "evaluations": len(evals),
        "flight_s": duration,
        "cost_start": start[2],
        "cost_best": best[2],
        "attitude_pole_1_s": best[0],
        "position_pole_1_s": best[1],
        "converged": bool(res.success),
    }
