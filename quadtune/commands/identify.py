"""``quadtune identify``: the vehicle model from its own flight log.

One PX4 ULog, read by :func:`quadtune.ulog.reader.load_flight` (as ``trim`` and ``analyze``
read it), gives:

- **hover thrust**: ``trim``'s estimator (:func:`quadtune.estimate.hover.hover_thrust_in_window`)
  over the longest steady hover that :func:`quadtune.ulog.segments.hover_candidates` finds,
  beside the log's ``MPC_THR_HOVER`` and PX4's own ``hover_thrust_estimate``;
- **attitude lag** per axis: a first-order lag plus dead time fitted to
  ``vehicle_attitude_setpoint`` against ``vehicle_attitude`` while flying
  (:mod:`quadtune.estimate.lag`); the lag is ``T + d``;
- **rate step response** per axis: Flight Review's windowed Wiener deconvolution of
  ``vehicle_rates_setpoint`` against ``vehicle_angular_velocity``
  (:mod:`quadtune.estimate.step_response`);
- **linear drag**: the horizontal force balance with the config's mass
  (:func:`quadtune.estimate.drag.fit_drag`);
- **motor time constant**: ``actuator_motors`` against the angular acceleration
  (:func:`quadtune.estimate.drag.fit_motor_tau`).

Each estimate has its 95 % interval and the samples it used, or is None with one line saying
why (:attr:`Estimate.reason`). Only readable-log problems raise; what a log lacks for one
estimate never stops the others.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadtune.configedit import WriteSummary, check_config_writable, write_values
from quadtune.core.errors import ConfigError, LogError, QuadtuneError
from quadtune.core.frames import dcm_from_quat, euler_from_quat
from quadtune.core.params import Offboard, Scenario
from quadtune.estimate import drag as est_drag
from quadtune.estimate import lag as est_lag
from quadtune.estimate import step_response as est_step
from quadtune.estimate import trim as est_trim
from quadtune.fileio import check_writable
from quadtune.ulog.reader import FlightLog, Series, load_flight
from quadtune.ulog.segments import (
    HoverThresholds,
    hover_candidates,
    require_flight,
    runs,
)

__all__ = [
    "AXES",
    "Estimate",
    "IdentifyOptions",
    "IdentifyResult",
    "LagTrace",
    "identify_log",
    "store_model",
    "model_values",
    "check_plot_dir",
    "identify_and_store",
]

AXES = ("roll", "pitch", "yaw")
#: Uniform grids [s]: attitude fit, rate deconvolution, drag, motors.
LAG_DT_S = 0.02
RATE_DT_S = 0.004
DRAG_DT_S = 0.02
MOTOR_DT_S = 0.004
#: A flying run shorter than this is not used [s]; a sample gap longer than this splits runs.
MIN_RUN_S = 2.0
MAX_GAP_S = 0.25
#: The attitude setpoint must move at least this much (std, deg) for a lag fit.
MIN_SETPOINT_STD_DEG = 0.5
#: A fit explaining less than this share of the response's variance is not reported.
MIN_R2 = 0.5
#: Drag needs this long above this speed.
DRAG_MIN_SPEED_M_S = 1.0
DRAG_MIN_FAST_S = 2.0
#: The motor fit: both signals low-passed (zero phase) below this, closed-loop noise removed.
MOTOR_LOWPASS_HZ = 5.0
#: ... and then fitted every this many grid samples (50 Hz: ten times the low-pass).
MOTOR_DECIMATE = 5
MOTOR_MIN_RATE_DEG_S = 30.0
#: The step response is doubtful when its final value is outside 1 +- this.
STEP_FINAL_TOLERANCE = 0.3


@dataclass(frozen=True)
class Estimate:
    """One identified number, or None with the reason; ``detail`` holds its by-products."""

    value: float | None
    ci: tuple[float, float] | None = None
    n_samples: int = 0
    reason: str | None = None
    detail: Mapping[str, Any] = field(default_factory=dict)
    note: str | None = None  # a caveat on a value that is reported

    @classmethod
    def null(cls, reason: str, **detail: Any) -> Estimate:
        return cls(None, None, 0, reason, detail)


@dataclass(frozen=True)
class LagTrace:
    """Setpoint, response and the fitted model of one axis on the fit's grid (rad)."""

    t_s: np.ndarray
    setpoint: np.ndarray
    response: np.ndarray
    fitted: np.ndarray


@dataclass(frozen=True)
class IdentifyOptions:
    window_s: tuple[float, float] | None = None
    thresholds: HoverThresholds = field(default_factory=HoverThresholds)


@dataclass(frozen=True)
class IdentifyResult:
    """Everything ``identify`` reports."""

    log_path: Path
    config_path: Path | None
    window_s: tuple[float, float] | None
    flying_s: tuple[tuple[float, float], ...]
    hover_thrust: Estimate
    attitude_lag: Mapping[str, Estimate]
    rate_step: Mapping[str, Estimate]
    drag: Estimate
    motor_time_constant: Estimate
    sources: Mapping[str, str]
    warnings: tuple[str, ...]
    lag_traces: Mapping[str, LagTrace] = field(default_factory=dict)
    step_responses: Mapping[str, est_step.StepResponse] = field(default_factory=dict)
    written: WriteSummary | None = None
    plot_paths: tuple[Path, ...] = ()
    #: The log's own attitude-loop gains (PX4 parameters), for the stand-in's inner loop.
    attitude_gains: Mapping[str, float] = field(default_factory=dict)

    def estimates(self) -> dict[str, Estimate]:
        """Every estimate by its JSON name."""
        out = {"hover_thrust": self.hover_thrust}
        out |= {f"attitude_lag_s.{a}": e for a, e in self.attitude_lag.items()}
        out |= {f"rate_step_response.{a}": e for a, e in self.rate_step.items()}
        out |= {"drag_coeff_n_s_m": self.drag, "motor_time_constant_s": self.motor_time_constant}
        return out


# --- the data: flying runs on uniform grids --------------------------------------------------


@dataclass(frozen=True)
class _Runs:
    """The flying time (within --window) as ``[t0, t1)`` runs."""

    spans: tuple[tuple[float, float], ...]

    def grids(self, dt_s: float) -> list[np.ndarray]:
        return [np.arange(t0, t1, dt_s) for t0, t1 in self.spans if t1 - t0 >= MIN_RUN_S]


def _flying_runs(log: FlightLog, window: tuple[float, float] | None) -> _Runs:
    """Armed-and-airborne runs, clipped to ``window`` (raises NoFlightError when never flying)."""
    flying = require_flight(log)
    spans = []
    for iv in flying:
        t0, t1 = iv.t0_s, iv.t1_s
        if window is not None:
            t0, t1 = max(t0, window[0]), min(t1, window[1])
        if t1 > t0:
            spans.append((t0, t1))
    return _Runs(tuple(spans))


def _covered(series: Series, grid: np.ndarray) -> np.ndarray:
    """Grid points within ``MAX_GAP_S`` of a sample on both sides (no dropout bridged)."""
    t = series.t_s
    i = np.clip(np.searchsorted(t, grid), 1, max(t.size - 1, 1))
    ok = (grid >= t[0]) & (grid <= t[-1])
    if t.size > 1:
        ok &= (t[i] - t[i - 1]) <= MAX_GAP_S
    return ok


def _pieces(grid: np.ndarray, ok: np.ndarray, dt_s: float) -> list[slice]:
    """Runs of ``ok`` on ``grid`` of at least :data:`MIN_RUN_S`."""
    return [slice(a, b) for a, b in runs(ok) if (b - a) * dt_s >= MIN_RUN_S]


def _interp(series: Series, grid: np.ndarray, cols: Sequence[int] | None = None) -> np.ndarray:
    v = np.asarray(series.values, float)
    v = v.reshape(v.shape[0], -1)
    cols = range(v.shape[1]) if cols is None else cols
    return np.column_stack([np.interp(grid, series.t_s, v[:, c]) for c in cols])


def _quat_on(series: Series, grid: np.ndarray, hold: bool) -> np.ndarray:
    """Quaternions at ``grid``: held (setpoints) or interpolated and renormalised."""
    if hold:
        return est_trim.hold(series.t_s, series.values, grid)
    q = _interp(series, grid)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


# --- hover thrust ----------------------------------------------------------------------------


def _hover(log: FlightLog, options: IdentifyOptions, warnings: list[str]) -> Estimate:
    from quadtune.estimate.hover import hover_thrust_in_window, px4_hover_thrust

    th = options.thresholds
    kept = [c for c in hover_candidates(log, th) if c.kept]
    if options.window_s is not None:
        w0, w1 = options.window_s
        kept = [
            dataclasses.replace(c, t0_s=max(c.t0_s, w0), t1_s=min(c.t1_s, w1))
            for c in kept
            if min(c.t1_s, w1) - max(c.t0_s, w0) >= th.min_duration_s
        ]
    if not kept:
        return Estimate.null(
            f"no steady hover of {th.min_duration_s:g} s (|v| < {th.max_speed_m_s:g} m/s,"
            f" |omega| < {th.max_rate_deg_s:g} deg/s) while flying"
            + ("" if options.window_s is None else " in --window")
        )
    best = max(kept, key=lambda c: c.duration_s)
    window = (best.t0_s, best.t1_s)
    est = hover_thrust_in_window(log, window, warnings)
    param, px4_est = px4_hover_thrust(log, window)
    detail = {"window_s": [round(window[0], 3), round(window[1], 3)],
              "mpc_thr_hover": param, "px4_hover_thrust_estimate": px4_est}  # fmt: skip
    if est is None:
        return Estimate.null("no thrust setpoint in the log", **detail)
    return Estimate(
        float(est.mean[0]), (float(est.ci_low[0]), float(est.ci_high[0])), est.n, None, detail
    )


# --- attitude lag ----------------------------------------------------------------------------


def _lag_axis(
    segs: list[tuple[np.ndarray, np.ndarray]], grid_t: list[np.ndarray], axis: str
) -> tuple[Estimate, LagTrace | None]:
    n = sum(u.size for u, _ in segs)
    if n * LAG_DT_S < 2 * MIN_RUN_S:
        return Estimate.null(
            f"only {n * LAG_DT_S:.1f} s of flight with attitude and setpoint"
        ), None
    sp_std = math.degrees(float(np.std(np.concatenate([u - u.mean() for u, _ in segs]))))
    if sp_std < MIN_SETPOINT_STD_DEG:
        return Estimate.null(
            f"the {axis} setpoint hardly moves (std {sp_std:.2f} deg < {MIN_SETPOINT_STD_DEG:g}):"
            " no manoeuvres to fit a lag to"
        ), None
    fit = est_lag.fit_lag(segs, LAG_DT_S)
    detail = {
        "time_constant_s": fit.time_constant_s,
        "time_constant_ci_s": list(fit.time_constant_ci_s),
        "dead_time_s": fit.dead_time_s,
        "dead_time_ci_s": list(fit.dead_time_ci_s),
        "r2": fit.r2,
        "rms_residual_deg": math.degrees(fit.rms_residual),
        "setpoint_std_deg": sp_std,
        "n_eff": fit.n_eff,
    }
    model = est_lag.fitted(segs, LAG_DT_S, fit)
    nan = np.array([np.nan])
    trace = LagTrace(
        np.concatenate([np.concatenate([t, nan]) for t in grid_t]),
        np.concatenate([np.concatenate([u, nan]) for u, _ in segs]),
        np.concatenate([np.concatenate([y, nan]) for _, y in segs]),
        np.concatenate([np.concatenate([m, nan]) for m in model]),
    )
    if fit.time_constant_s <= 1.01 * est_lag.T_BOUNDS_S[0] and fit.dead_time_s < LAG_DT_S:
        return Estimate.null(
            f"the {axis} setpoint follows the {axis} itself (the fitted lag is at its lower"
            " bound): the log does not command this axis",
            **detail,
        ), trace
    if not fit.r2 >= MIN_R2:
        return Estimate.null(
            f"a first-order lag explains only {100 * fit.r2:.0f} % of the {axis} response"
            f" (needs {100 * MIN_R2:.0f} %): not a first-order loop, or too little excitation",
            **detail,
        ), trace
    return Estimate(fit.lag_s, fit.lag_ci_s, fit.n_samples, None, detail), trace


def _attitude_lag(log: FlightLog, fr: _Runs) -> tuple[dict[str, Estimate], dict[str, LagTrace]]:
    if log.q_att is None or log.q_sp is None or not len(log.q_att) or not len(log.q_sp):
        why = "topic 'vehicle_attitude' or 'vehicle_attitude_setpoint' (q_d) is missing"
        return {a: Estimate.null(why) for a in AXES}, {}
    per_axis: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {0: [], 1: [], 2: []}
    times: list[np.ndarray] = []
    for grid in fr.grids(LAG_DT_S):
        q_sp = _quat_on(log.q_sp, grid, hold=True)
        ok = _covered(log.q_att, grid) & _covered(log.q_sp, grid) & np.isfinite(q_sp).all(1)
        for sl in _pieces(grid, ok, LAG_DT_S):
            e_sp = np.unwrap(euler_from_quat(q_sp[sl]), axis=0)
            e_at = np.unwrap(euler_from_quat(_quat_on(log.q_att, grid[sl], hold=False)), axis=0)
            # the yaw of both on the same branch: the setpoint's within pi of the response's
            e_sp[:, 2] -= 2 * np.pi * np.round((e_sp[0, 2] - e_at[0, 2]) / (2 * np.pi))
            times.append(grid[sl])
            for j in range(3):
                per_axis[j].append((e_sp[:, j], e_at[:, j]))
    estimates, traces = {}, {}
    for j, axis in enumerate(AXES):
        est, trace = _lag_axis(per_axis[j], times, axis)
        estimates[axis] = est
        if trace is not None:
            traces[axis] = trace
    return estimates, traces


# --- rate step response ----------------------------------------------------------------------


def _rate_step(
    log: FlightLog, fr: _Runs
) -> tuple[dict[str, Estimate], dict[str, est_step.StepResponse]]:
    sp, om = log.rates_sp_frd_rad_s, log.omega_frd_rad_s
    if sp is None or om is None or not len(sp) or not len(om):
        why = "topic 'vehicle_rates_setpoint' or 'vehicle_angular_velocity' is missing"
        return {a: Estimate.null(why) for a in AXES}, {}
    u_parts: list[np.ndarray] = []
    y_parts: list[np.ndarray] = []
    for grid in fr.grids(RATE_DT_S):
        ok = _covered(sp, grid) & _covered(om, grid)
        for sl in _pieces(grid, ok, RATE_DT_S):
            u_parts.append(np.degrees(est_trim.hold(sp.t_s, sp.values, grid[sl])))
            y_parts.append(np.degrees(_interp(om, grid[sl])))
    rate_hz = min(_rate_hz(sp), _rate_hz(om))
    estimates: dict[str, Estimate] = {}
    responses: dict[str, est_step.StepResponse] = {}
    for j, axis in enumerate(AXES):
        if not u_parts:
            estimates[axis] = Estimate.null(
                f"no {MIN_RUN_S:g} s of flight with rate setpoint and rates"
            )
            continue
        try:
            r = _step_over_runs([u[:, j] for u in u_parts], [y[:, j] for y in y_parts])
        except LogError as exc:
            estimates[axis] = Estimate.null(str(exc))
            continue
        responses[axis] = r
        estimates[axis] = _step_estimate(r, axis, rate_hz)
    return estimates, responses


def _rate_hz(s: Series) -> float:
    d = np.diff(s.t_s)
    return float(1.0 / np.median(d)) if d.size else 0.0


def _step_over_runs(us: list[np.ndarray], ys: list[np.ndarray]) -> est_step.StepResponse:
    """One step response over all runs: the runs joined with a second of zeros between them
    (the Hann-windowed frames across a join see only one side's data)."""
    gap = np.zeros(int(est_step.FRAME_S / RATE_DT_S))
    u = np.concatenate([np.concatenate([x, gap]) for x in us])
    y = np.concatenate([np.concatenate([x, gap]) for x in ys])
    return est_step.step_response(u, y, RATE_DT_S)


def _step_estimate(r: est_step.StepResponse, axis: str, rate_hz: float) -> Estimate:
    detail = {
        "final_value": r.final_value,
        "plain_mean_final_value": float(r.mean[int(0.6 * r.mean.size) :].mean()),
        "rise_time_s": r.rise_time_s,
        "overshoot_pct": r.overshoot_pct,
        "settling_time_s": r.settling_time_s,
        "peak_time_s": r.peak_time_s,
        "frames_used": r.n_frames,
        "frames_total": r.n_frames_total,
        "log_rate_hz": rate_hz,
    }
    notes = []
    if abs(r.final_value - 1.0) > STEP_FINAL_TOLERANCE:
        notes.append(
            f"the {axis} response settles at {r.final_value:.2f}, not near 1: the rate setpoint"
            " lacks broadband content (steps, quick stick inputs) for the deconvolution"
        )
    if rate_hz < 2 * est_step.CUT_HZ:
        notes.append(
            f"rates logged at {rate_hz:.0f} Hz, below twice the {est_step.CUT_HZ:g} Hz the"
            " deconvolution trusts: the response is smoothed"
        )
    note = "; ".join(notes) or None
    if r.rise_time_s is None:
        return dataclasses.replace(
            Estimate.null(
                f"the {axis} response does not rise to a final value (it ends at"
                f" {r.final_value:.2f}): too little rate input for the deconvolution",
                **detail,
            ),
            n_samples=r.n_frames,
            note=note,
        )
    return Estimate(r.rise_time_s, None, r.n_frames, None, detail, note)


# --- drag and motors -------------------------------------------------------------------------


def _drag(log: FlightLog, fr: _Runs, scenario: Scenario | None, hover: Estimate) -> Estimate:
    th = log.thrust_sp_norm
    if th is None or log.q_att is None or not len(th) or not len(log.q_att):
        return Estimate.null("needs the thrust setpoint and the attitude; the log lacks one")
    h, h_src = _hover_for_drag(log, fr, hover)
    if h is None:
        return Estimate.null("no hover thrust to scale the thrust setpoint with")
    v_all, a_all, t_all = [], [], []
    for grid in fr.grids(DRAG_DT_S):
        ok = _covered(log.vel_ned_m_s, grid) & _covered(th, grid) & _covered(log.q_att, grid)
        for sl in _pieces(grid, ok, DRAG_DT_S):
            g = grid[sl]
            v = _interp(log.vel_ned_m_s, g, (0, 1))
            r = dcm_from_quat(_quat_on(log.q_att, g, hold=False))
            tz = est_trim.hold(th.t_s, th.values, g).reshape(-1)
            v_all.append(v)
            a_all.append(est_drag.derivative(v, DRAG_DT_S))
            t_all.append(tz[:, None] * r[:, 0:2, 2])
    if not v_all:
        return Estimate.null(f"no {MIN_RUN_S:g} s of flight with velocity, thrust and attitude")
    v = np.concatenate(v_all)
    speed = np.hypot(v[:, 0], v[:, 1])
    fast_s = float((speed >= DRAG_MIN_SPEED_M_S).sum() * DRAG_DT_S)
    if fast_s < DRAG_MIN_FAST_S:
        return Estimate.null(
            f"no steady forward flight: {fast_s:.1f} s above {DRAG_MIN_SPEED_M_S:g} m/s (needs"
            f" {DRAG_MIN_FAST_S:g} s; top speed {float(speed.max()):.2f} m/s)"
        )
    fit = est_drag.fit_drag(v, np.concatenate(a_all), np.concatenate(t_all), h)
    detail = {
        "drag_per_mass_1_s": fit.drag_per_mass_1_s,
        "drag_per_mass_ci_1_s": list(fit.ci_1_s),
        "bias_m_s2": list(fit.bias_m_s2),
        "r2": fit.r2,
        "n_eff": fit.n_eff,
        "hover_thrust": h,
        "hover_thrust_source": h_src,
        "time_above_speed_s": fast_s,
        "top_speed_m_s": float(speed.max()),
    }
    if scenario is None:
        return Estimate.null(
            f"needs --config CONFIG for vehicle.mass_kg (k/m = {fit.drag_per_mass_1_s:.3f} 1/s)",
            **detail,
        )
    m = scenario.vehicle.mass_kg
    detail["mass_kg"] = m
    lo, hi = fit.ci_1_s
    return Estimate(m * fit.drag_per_mass_1_s, (m * lo, m * hi), fit.n_samples, None, detail)


def _hover_for_drag(log: FlightLog, fr: _Runs, hover: Estimate) -> tuple[float | None, str]:
    """The hover thrust that scales the thrust: the identified one, else MPC_THR_HOVER."""
    if hover.value is not None:
        return hover.value, "identified (steady hover)"
    param = log.parameters.get("MPC_THR_HOVER")
    if param is not None and 0 < float(param) < 1:
        return float(param), "the log's MPC_THR_HOVER (no steady hover)"
    return None, ""


def _motor_tau(log: FlightLog, fr: _Runs) -> Estimate:
    from scipy.signal import butter, sosfiltfilt

    mo, om = log.motors_norm, log.omega_frd_rad_s
    if mo is None or om is None or not len(mo) or not len(om):
        return Estimate.null("topic 'actuator_motors' or 'vehicle_angular_velocity' is missing")
    sos = butter(2, MOTOR_LOWPASS_HZ, fs=1.0 / MOTOR_DT_S, output="sos")
    cmd_parts, acc_parts, peak = [], [], 0.0
    for grid in fr.grids(MOTOR_DT_S):
        ok = _covered(mo, grid) & _covered(om, grid)
        for sl in _pieces(grid, ok, MOTOR_DT_S):
            m = est_trim.hold(mo.t_s, mo.values, grid[sl])
            if m.shape[1] < 4 or not np.isfinite(m[:, :4]).all():
                continue
            w = _interp(om, grid[sl], (0, 1))
            peak = max(peak, float(np.degrees(np.abs(w)).max()))
            acc = est_drag.derivative(w, MOTOR_DT_S, 0.02)
            k = MOTOR_DECIMATE
            cmd_parts.append(sosfiltfilt(sos, est_drag.motor_torques(m), axis=0)[::k])
            acc_parts.append(sosfiltfilt(sos, acc, axis=0)[::k])
    if not cmd_parts:
        return Estimate.null(f"no {MIN_RUN_S:g} s of flight with motor commands and rates")
    if peak < MOTOR_MIN_RATE_DEG_S:
        return Estimate.null(
            f"no fast manoeuvres: body rates reach {peak:.0f} deg/s (needs"
            f" {MOTOR_MIN_RATE_DEG_S:g})"
        )
    motor_hz = _rate_hz(mo)
    fit = est_drag.fit_motor_tau(
        np.concatenate(cmd_parts), np.concatenate(acc_parts), MOTOR_DT_S * MOTOR_DECIMATE
    )
    detail = {"r2": fit.r2, "n_eff": fit.n_eff, "lowpass_hz": MOTOR_LOWPASS_HZ,
              "motor_log_rate_hz": motor_hz}  # fmt: skip
    if not fit.r2 >= MIN_R2:
        return Estimate.null(
            f"the motor lag explains only {100 * fit.r2:.0f} % of the angular acceleration"
            f" (needs {100 * MIN_R2:.0f} %)",
            **detail,
        )
    return Estimate(fit.tau_s, fit.ci_s, fit.n_samples, None, detail)


# --- the command -----------------------------------------------------------------------------


def _guard(what: str, fn: Callable[[], Any], nulls: Callable[[str], Any]) -> Any:
    """``fn()``, or ``nulls(reason)`` when the log lacks what this estimate needs."""
    try:
        return fn()
    except (LogError, ValueError, np.linalg.LinAlgError) as exc:
        if isinstance(exc, QuadtuneError) and not isinstance(exc, LogError):
            raise
        return nulls(f"{what}: {exc}" if not isinstance(exc, LogError) else str(exc))


def identify_log(
    log_path: Path | str,
    config_path: Path | str | None = None,
    overrides: Sequence[str] = (),
    options: IdentifyOptions | None = None,
) -> IdentifyResult:
    """Identify the model from the log at ``log_path`` (nothing is written)."""
    from quadtune.config import load_config
    from quadtune.resources import scenario_path

    options = options or IdentifyOptions()
    log_path = Path(log_path)
    if overrides and config_path is None:
        raise ConfigError("--set needs --config CONFIG (the scenario whose values it overrides)")
    scenario = None
    if config_path is not None:
        scenario = load_config(scenario_path(Path(config_path)), overrides)
    log = load_flight(log_path)
    warnings = list(log.warnings)
    try:
        fr = _flying_runs(log, options.window_s)
    except LogError as exc:
        return _all_null(log, config_path, options, str(exc), warnings)
    hover = _guard("hover thrust", lambda: _hover(log, options, warnings), Estimate.null)
    lag, traces = _guard(
        "attitude lag",
        lambda: _attitude_lag(log, fr),
        lambda r: ({a: Estimate.null(r) for a in AXES}, {}),
    )
    step, responses = _guard(
        "rate step response",
        lambda: _rate_step(log, fr),
        lambda r: ({a: Estimate.null(r) for a in AXES}, {}),
    )
    drag = _guard("drag", lambda: _drag(log, fr, scenario, hover), Estimate.null)
    motor = _guard("motor time constant", lambda: _motor_tau(log, fr), Estimate.null)
    return IdentifyResult(
        log_path=log_path,
        config_path=None if config_path is None else Path(config_path),
        window_s=options.window_s,
        flying_s=fr.spans,
        hover_thrust=hover,
        attitude_lag=lag,
        rate_step=step,
        drag=drag,
        motor_time_constant=motor,
        sources=log.sources,
        warnings=tuple(warnings),
        lag_traces=traces,
        step_responses=responses,
        attitude_gains={p: float(log.parameters[p]) for p in ATTITUDE_GAINS if p in log.parameters},
    )


def _all_null(
    log: FlightLog,
    config_path: Path | str | None,
    options: IdentifyOptions,
    reason: str,
    warnings: list[str],
) -> IdentifyResult:
    null = Estimate.null(reason)
    return IdentifyResult(
        log_path=log.path,
        config_path=None if config_path is None else Path(config_path),
        window_s=options.window_s,
        flying_s=(),
        hover_thrust=null,
        attitude_lag={a: null for a in AXES},
        rate_step={a: null for a in AXES},
        drag=null,
        motor_time_constant=null,
        sources=log.sources,
        warnings=tuple(warnings),
    )


# --- --write ---------------------------------------------------------------------------------

#: The config keys ``--write`` may set (:func:`model_values`).
WRITE_KEYS = (
    "trim.hover_thrust",
    "offboard.attitude_time_constant_s",
    "offboard.attitude_dead_time_s",
    "offboard.lead_s",
    "offboard.lag_s",
    "offboard.drag_coeff_n_s_m",
    "disturbances.wind.drag_coeff_n_s_m",
    "vehicle.motor_time_constant_s",
    "sitl.px4.MC_ROLL_P",
    "sitl.px4.MC_PITCH_P",
    "sitl.px4.MC_YAW_P",
    "sitl.attitude_delay_s",
)
DECIMALS = {
    "trim.hover_thrust": 4,
    "offboard.attitude_time_constant_s": 4,
    "offboard.attitude_dead_time_s": 4,
    "offboard.lead_s": 4,
    "offboard.lag_s": 4,
    "vehicle.motor_time_constant_s": 4,
    "sitl.attitude_delay_s": 4,
}
#: PX4's attitude gains: the stand-in (``sitl.px4``) flies the log's own values, so its
#: attitude loop has the lag the vehicle showed.
ATTITUDE_GAINS = ("MC_ROLL_P", "MC_PITCH_P", "MC_YAW_P")


def model_values(
    result: IdentifyResult, lead_filter_s: float = Offboard().lead_filter_s
) -> dict[str, float]:
    """The config values the result gives (a key is absent when its estimate is None).

    The tilt axes (roll and pitch, which make the horizontal motion the law predicts) give
    PX4's attitude response as the means of their fitted time constant ``T`` and dead time
    ``d`` (``offboard.attitude_time_constant_s``, ``attitude_dead_time_s``: design's model of
    the inner loop), and fly's compensation of it: the tilt lead cancels the first-order part,
    ``lead_s = T - lead_filter_s`` (the lead's derivative low-pass adds ``lead_filter_s`` back),
    and the state is predicted over what the lead cannot cancel, ``lag_s = d + lead_filter_s``;
    the two add up to the identified lag ``T + d``, counted once. The drag goes to both the
    vehicle's drag (the simulator and ``sitl`` fly it) and ``fly``'s feed-forward; with a lag,
    the log's own attitude gains (``MC_ROLL_P``, ``MC_PITCH_P``, ``MC_YAW_P``) go to
    ``sitl.px4``, the stand-in's inner loop.
    """
    out: dict[str, float] = {}
    if result.hover_thrust.value is not None:
        out["trim.hover_thrust"] = result.hover_thrust.value
    tilt = [result.attitude_lag[a] for a in ("roll", "pitch")]
    known = [e for e in tilt if e.value is not None]
    if known:
        tau = float(np.mean([e.detail["time_constant_s"] for e in known]))
        dead = float(np.mean([e.detail["dead_time_s"] for e in known]))
        lead = max(tau - lead_filter_s, 0.0)
        out["offboard.attitude_time_constant_s"] = tau
        out["offboard.attitude_dead_time_s"] = dead
        out["offboard.lead_s"] = lead
        out["offboard.lag_s"] = tau + dead - lead
    if result.drag.value is not None:
        out["offboard.drag_coeff_n_s_m"] = result.drag.value
        out["disturbances.wind.drag_coeff_n_s_m"] = result.drag.value
    if result.motor_time_constant.value is not None:
        out["vehicle.motor_time_constant_s"] = result.motor_time_constant.value
    if known:
        for name, value in result.attitude_gains.items():
            out[f"sitl.px4.{name}"] = value
        gains = [result.attitude_gains.get(n) for n in ("MC_ROLL_P", "MC_PITCH_P")]
        p_known = [g for g in gains if g]
        if p_known:  # the stand-in's P loop is 1 / P; the rest of PX4's phase is a delay
            t_model = len(p_known) / sum(p_known)
            out["sitl.attitude_delay_s"] = est_lag.matching_delay_s(tau, dead, t_model)
    return {k: round(v, DECIMALS.get(k, 3)) + 0.0 for k, v in out.items()}


def provenance(result: IdentifyResult) -> str:
    """``identified from LOG [window T0:T1]``: the comment each written key carries."""
    where = f"identified from {result.log_path.name}"
    if result.window_s is not None:
        where += f" window {result.window_s[0]:g}:{result.window_s[1]:g} s"
    return where


def store_model(
    result: IdentifyResult, write_path: Path | str, *, force: bool = False
) -> IdentifyResult:
    """Write :func:`model_values` into ``write_path`` (backup, comments kept), each commented;
    the lead/prediction split uses that config's own ``offboard.lead_filter_s``."""
    from quadtune.config import load_config

    values = model_values(result, load_config(Path(write_path)).offboard.lead_filter_s)
    if not values:
        raise LogError(f"{result.log_path}: nothing identified, nothing to --write")
    summary = write_values(
        write_path, values, "identified model", force=force, comments=_comments(result, values)
    )
    return dataclasses.replace(result, written=summary)


def _comments(result: IdentifyResult, values: Mapping[str, float]) -> dict[str, str]:
    base = provenance(result)
    out = {}
    for key in values:
        window = result.hover_thrust.detail.get("window_s") if key == "trim.hover_thrust" else None
        if key.startswith("sitl.px4."):
            out[key] = f"the vehicle's own value, from {result.log_path.name}"
        else:
            out[key] = base if window is None else f"{base} hover {window[0]:g}-{window[1]:g} s"
    return out


def check_plot_dir(path: Path) -> Path:
    """``--plot DIR`` must be a directory we may write (created if missing); before any work."""
    path = Path(path)
    check_writable(path, "--plot directory", ConfigError, directory=True)
    return path


def identify_and_store(
    log_path: Path | str,
    config_path: Path | str | None = None,
    overrides: Sequence[str] = (),
    options: IdentifyOptions | None = None,
    *,
    plot_dir: Path | None = None,
    save_plots: Callable[[IdentifyResult, Path], Sequence[Path]] | None = None,
    write_path: Path | str | None = None,
    force: bool = False,
) -> IdentifyResult:
    """``identify``: the output paths checked before any work, the model identified (the
    config to write doubles as the vehicle config), the plots saved (``save_plots(result,
    plot_dir)``), then the write when the log has a flight (:func:`store_model`)."""
    if plot_dir is not None:
        check_plot_dir(plot_dir)
    if write_path is not None:
        check_config_writable(write_path, force=force)
    vehicle_config = config_path if config_path is not None else write_path
    result = identify_log(log_path, vehicle_config, overrides, options)
    if plot_dir is not None:
        if save_plots is None:
            raise TypeError("identify_and_store: plot_dir without save_plots")
        result = dataclasses.replace(result, plot_paths=tuple(save_plots(result, plot_dir)))
    if write_path is not None and result.flying_s:
        result = store_model(result, write_path, force=force)
    return result
