"""``quadtune trim``: load a hover log, pick the window, estimate the trim, return a result.

The log is read by :func:`quadtune.ulog.reader.load_flight` and the hover found by
:func:`quadtune.ulog.segments.hover_candidates` (the same code ``analyze`` uses); the estimators
are in :mod:`quadtune.estimate.trim`. docs/commands/trim.md defines every number reported.

Method choice (``method=None``): **A** when a config is given and the log was flown by the
structural law (its parameters hold ``TRJ_K_ROLL``, which ``upload`` and ``simulate`` set), or when
the log has no torque setpoint; otherwise **B**.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from quadtune.configedit import WriteSummary, check_config_writable, write_trim
from quadtune.core.errors import ConfigError, MissingTopicError, NoFlightError
from quadtune.core.frames import euler_from_quat
from quadtune.core.params import Scenario
from quadtune.estimate import trim as core_trim
from quadtune.estimate.hover import hover_thrust_in_window, need_samples, px4_hover_thrust
from quadtune.fileio import check_writable
from quadtune.ulog.reader import FlightLog, load_flight
from quadtune.ulog.segments import (
    HoverCandidate,
    HoverThresholds,
    hover_candidates,
    in_window,
    require_flight,
    window_candidate,
)

__all__ = [
    "TrimOptions",
    "TrimResult",
    "TrimRun",
    "run_trim",
    "trim_log",
    "store_trim",
    "trim_and_store",
    "plot_file",
    "choose_method",
    "structural_marker",
]

#: The config field whose parameter only a vehicle (or simulation) flying the structural law has.
STRUCTURAL_FIELD = "gains.k_roll"
#: The config fields of the trim the flight had (FRD, N*m), logged as the parameters upload sets.
TRIM_FIELDS = ("trim.torque_frd_nm[0]", "trim.torque_frd_nm[1]", "trim.torque_frd_nm[2]")


@functools.cache
def _param_names() -> dict[str, str]:
    """Config field -> PX4 parameter name, from the bundled map (the one source of the names)."""
    from quadtune.mavlink.parammap import load_param_map

    return {e.field: e.name for e in load_param_map()}


def structural_marker() -> str:
    """The log parameter that marks a flight by the structural law (``TRJ_K_ROLL``)."""
    return _param_names()[STRUCTURAL_FIELD]


def trim_params() -> tuple[str, ...]:
    """The log parameters holding the flown trim (``TRJ_TRIM_X/Y/Z``)."""
    names = _param_names()
    return tuple(names[f] for f in TRIM_FIELDS)


@dataclass(frozen=True)
class TrimOptions:
    """What to estimate and where: method, window, hover criteria."""

    method: Literal["A", "B"] | None = None
    window_s: tuple[float, float] | None = None
    thresholds: HoverThresholds = field(default_factory=HoverThresholds)


@dataclass(frozen=True)
class TrimResult:
    """Everything ``trim`` reports. Arrays are per FRD axis (x, y, z)."""

    log_path: Path
    method: str
    method_reason: str
    window_s: tuple[float, float]
    window_source: str
    estimate: core_trim.TorqueEstimate | None  # None: method B without a vehicle config
    window_terms_frd_nm: np.ndarray | None  # method A: the finite-window terms in the estimate
    offset_norm: core_trim.MeanCI | None
    torque_scale_frd_nm: np.ndarray | None
    trim_flown_source: str | None
    error_rad: core_trim.MeanCI | None  # method A: mean attitude error E
    hover_thrust: core_trim.MeanCI | None
    candidates: tuple[HoverCandidate, ...]
    chosen: HoverCandidate
    sources: dict[str, str]
    warnings: tuple[str, ...]
    config_path: Path | None
    # for the plot: attitude over the window
    att_t_s: np.ndarray
    euler_rad: np.ndarray
    euler_ref_rad: np.ndarray | None
    # hover thrust as PX4 has it: MPC_THR_HOVER and hover_thrust_estimate's mean in the window
    hover_thrust_param: float | None = None
    hover_thrust_px4_estimate: float | None = None
    hover_thrust_predicted: float | None = None  # the config's m g / (4 T_max)
    # method B, for the plot: the normalised torque setpoint averaged over the window
    torque_t_s: np.ndarray | None = None
    torque_sp_norm: np.ndarray | None = None

    @property
    def significant(self) -> tuple[bool, bool, bool] | None:
        """Per axis: the correction's 95 % CI excludes zero (None without an estimate).

        An axis whose correction CI contains zero is not significant: the log does not show
        that the trim flown is wrong there, and ``--write`` leaves that axis as it is.
        """
        ci = self.correction_ci()
        if ci is None:
            return None
        lo, hi = np.asarray(ci.ci_low), np.asarray(ci.ci_high)
        x, y, z = (bool(v) for v in ~((lo <= 0.0) & (hi >= 0.0)))
        return x, y, z

    def correction_ci(self) -> core_trim.MeanCI | None:
        """What the log shows on top of the trim flown (method B: the whole offset)."""
        if self.estimate is not None:
            return self.estimate.correction_frd_nm
        return self.offset_norm

    @property
    def offset_frd_nm(self) -> np.ndarray | None:
        return None if self.estimate is None else self.estimate.offset_frd_nm.mean

    @property
    def n_samples(self) -> int:
        if self.estimate is not None:
            return self.estimate.offset_frd_nm.n
        return 0 if self.offset_norm is None else self.offset_norm.n

    def offset_ci_source(self) -> core_trim.MeanCI | None:
        """The interval behind ``n_eff``: the N*m estimate, else the normalised one."""
        if self.estimate is not None:
            return self.estimate.offset_frd_nm
        return self.offset_norm


# --- the pieces --------------------------------------------------------------------------------


def choose_method(
    log: FlightLog, requested: str | None, scenario: Scenario | None
) -> tuple[str, str]:
    """The method to use and why (see the module docstring)."""
    has_sp = log.torque_sp_norm is not None and len(log.torque_sp_norm) > 0
    marker = structural_marker()
    structural = marker in log.parameters
    if requested is not None:
        method = requested.upper()
        if method not in ("A", "B"):
            raise ConfigError(f"--method {requested!r}: expected A or B")
        return method, "given by --method"
    if scenario is not None and structural:
        return "A", f"the log was flown by the structural law (parameter {marker})"
    if has_sp and log.torque_sp_norm is not None:
        return "B", f"the log holds the torque setpoint ({log.torque_sp_norm.source})"
    return "A", "the log holds no torque setpoint (vehicle_torque_setpoint, actuator_controls_0)"


def _explain(c: HoverCandidate, th: HoverThresholds) -> str:
    """Why a segment found under looser thresholds fails the real ones."""
    st = c.stats
    parts = []
    if c.t1_s - c.t0_s < th.min_duration_s + 2 * th.trim_s:
        parts.append(
            f"lasts {c.t1_s - c.t0_s:.1f} s (needs {th.min_duration_s:g} s after trimming"
            f" {th.trim_s:g} s at each end)"
        )
    for key, lim, label in (
        ("max_speed_m_s", th.max_speed_m_s, "max speed {:.3g} m/s (limit {:g})"),
        ("max_rate_deg_s", th.max_rate_deg_s, "max rate {:.3g} deg/s (limit {:g})"),
        ("max_thrust_std", th.max_thrust_std, "thrust std {:.3g} (limit {:g})"),
    ):
        v = st.get(key, math.nan)
        if math.isfinite(v) and v >= lim:
            parts.append(label.format(v, lim))
    return ", ".join(parts) or "steady only in pieces shorter than the minimum"


def _nearest(log: FlightLog, cands: Sequence[HoverCandidate], th: HoverThresholds) -> str:
    """The three longest near misses with the reasons they failed, for an error message.

    The detector's own rejected candidates come first; when it has none, it is run again with
    every threshold doubled and a 1 s minimum, and those segments are checked against ``th``.
    """
    rej = [(c, c.reason) for c in cands if not c.kept]
    if not rej:
        loose = HoverThresholds(
            max_speed_m_s=2 * th.max_speed_m_s,
            max_rate_deg_s=2 * th.max_rate_deg_s,
            max_thrust_std=2 * th.max_thrust_std,
            thrust_window_s=th.thrust_window_s,
            min_duration_s=min(1.0, th.min_duration_s),
            trim_s=0.0,
        )
        rej = [(c, _explain(c, th)) for c in hover_candidates(log, loose)]
    rej.sort(key=lambda cr: cr[0].t0_s - cr[0].t1_s)
    return "; ".join(f"{c.t0_s:.1f}-{c.t1_s:.1f} s: {r}" for c, r in rej[:3])


def pick_window(
    log: FlightLog, options: TrimOptions
) -> tuple[HoverCandidate, list[HoverCandidate], str]:
    """The window to estimate over, every candidate, and where the window came from."""
    if options.window_s is not None:
        t0, t1 = options.window_s
        cand = window_candidate(log, t0, t1, options.thresholds)
        try:
            detected = hover_candidates(log, options.thresholds) if require_flight(log) else []
        except NoFlightError:
            detected = []
        return cand, [cand, *detected], "--window"
    flying = require_flight(log)
    cands = hover_candidates(log, options.thresholds)
    kept = [c for c in cands if c.kept]
    if not kept:
        th = options.thresholds
        where = ", ".join(f"{iv.t0_s:.1f}-{iv.t1_s:.1f} s" for iv in flying[:3])
        near = _nearest(log, cands, th)
        raise NoFlightError(
            f"{log.path}: no steady hover of {th.min_duration_s:g} s or more (|v| <"
            f" {th.max_speed_m_s:g} m/s, |omega| < {th.max_rate_deg_s:g} deg/s, thrust std <"
            f" {th.max_thrust_std:g}) while flying ({where}); "
            + (
                f"nearest candidates: {near}"
                if near
                else "nothing came close, even at twice the thresholds"
            )
            + "; loosen the thresholds or give --window T0:T1"
        )
    best = max(kept, key=lambda c: c.t1_s - c.t0_s)
    return best, cands, "detected"


def _trim_flown(log: FlightLog, scenario: Scenario) -> tuple[np.ndarray, str]:
    """The trim the flight had: the log's TRJ_TRIM_* parameters, else the config's."""
    names = trim_params()
    if all(p in log.parameters for p in names):
        return np.array([float(log.parameters[p]) for p in names]), "log parameters"
    return np.asarray(scenario.trim.torque_frd_nm, dtype=float), "config trim.torque_frd_nm"


@dataclass(frozen=True)
class _Offset:
    """What one estimator gives (the TrimResult fields of the same names)."""

    estimate: core_trim.TorqueEstimate | None = None
    window_terms_frd_nm: np.ndarray | None = None
    error_rad: core_trim.MeanCI | None = None
    offset_norm: core_trim.MeanCI | None = None
    torque_scale_frd_nm: np.ndarray | None = None
    trim_flown_source: str | None = None


def _method_a(
    log: FlightLog,
    scenario: Scenario | None,
    att_t: np.ndarray,
    q_att: np.ndarray,
    q_ref: np.ndarray | None,
    window: tuple[float, float],
    warnings: list[str],
) -> _Offset:
    """Method A over the window's attitude samples (``q_ref`` held at their times)."""
    path = log.path
    if scenario is None:
        raise ConfigError(
            f"{path}: method A needs --config CONFIG for the inertia and the attitude"
            " gains (I k alpha); give one, or use --method B"
        )
    if q_ref is None or log.q_sp is None:
        raise MissingTopicError(
            f"{path}: topic 'vehicle_attitude_setpoint' (q_d) is missing; method A"
            " needs the attitude reference"
        )
    ok = np.isfinite(q_ref).all(axis=1)
    if not ok.all():
        warnings.append(
            f"{path}: {int((~ok).sum())} attitude sample(s) in the window have no valid"
            " reference (q_d) and were left out"
        )
    att_src = "?" if log.q_att is None else log.q_att.source
    sp_src = "?" if log.q_sp is None else log.q_sp.source
    need_samples(int(ok.sum()), path, f"{att_src} with {sp_src}", window)
    err = core_trim.attitude_error_rad(q_att[ok], q_ref[ok])
    flown, flown_source = _trim_flown(log, scenario)
    t_ok = att_t[ok]
    om = log.omega_frd_rad_s
    omega = None
    if om is not None and len(om):
        sel = in_window(om.t_s, window) & np.isfinite(om.values).all(axis=1)
        if sel.sum() >= 2:
            omega = (om.t_s[sel], om.values[sel])
    if omega is None:
        warnings.append(
            f"{path}: no body rates in the window; the I*mean(d omega/dt) term is left out"
        )
    terms = core_trim.window_terms_frd_nm(
        t_ok,
        euler_from_quat(q_att[ok]),
        euler_from_quat(q_ref[ok]),
        omega,
        scenario.vehicle,
        scenario.gains,
        scenario.controller.ref_derivatives,
    )
    estimate = core_trim.estimate_structural(err, scenario.vehicle, scenario.gains, flown, terms)
    return _Offset(
        estimate=estimate,
        window_terms_frd_nm=terms,
        error_rad=core_trim.mean_ci_columns(err),
        trim_flown_source=flown_source,
    )


def _method_b(
    log: FlightLog, scenario: Scenario | None, window: tuple[float, float], warnings: list[str]
) -> _Offset:
    """Method B over the window's torque-setpoint samples."""
    path = log.path
    sp = log.torque_sp_norm
    if sp is None or len(sp) == 0:
        raise MissingTopicError(
            f"{path}: method B needs the torque setpoint: topic 'vehicle_torque_setpoint'"
            " (xyz) or, on logs before v1.14, 'actuator_controls_0' (control[0..2])"
        )
    vals = sp.values[in_window(sp.t_s, window)]
    finite = np.isfinite(vals).all(axis=1)
    if not finite.all():
        warnings.append(
            f"{path}: {sp.source}: {int((~finite).sum())} non-finite sample(s) in the"
            " window were left out"
        )
        vals = vals[finite]
    need_samples(len(vals), path, sp.source, window)
    if scenario is None:
        warnings.append(
            f"{path}: no --config: offset_nm needs the vehicle's torque scale (arm, motors);"
            " only the normalised offset is reported"
        )
        return _Offset(offset_norm=core_trim.mean_ci_columns(vals))
    torque_scale = core_trim.torque_scale_frd_nm(scenario.vehicle)
    estimate = core_trim.estimate_setpoint(vals, torque_scale)
    return _Offset(
        estimate=estimate,
        offset_norm=estimate.offset_norm,
        torque_scale_frd_nm=torque_scale,
        trim_flown_source="the torque setpoint holds the whole command",
    )


#: The config's predicted hover thrust is "far" from the measured one beyond this ratio.
HOVER_PREDICTION_RATIO = 1.25


def _predicted_hover_thrust(
    scenario: Scenario | None,
    hover: core_trim.MeanCI | None,
    warnings: list[str],
    log_path: Path,
) -> float | None:
    """``m g / (4 T_max)`` of the config's vehicle; warns when far from the measured value."""
    if scenario is None:
        return None
    from quadtune.core.params import G_M_S2

    v = scenario.vehicle
    predicted = v.mass_kg * G_M_S2 / (4.0 * v.motor_max_thrust_n)
    measured = None if hover is None else float(hover.mean[0])
    if measured is not None and measured > 0:
        ratio = max(predicted / measured, measured / predicted)
        if ratio > HOVER_PREDICTION_RATIO:
            warnings.append(
                f"{log_path}: the config's vehicle predicts a hover thrust of {predicted:.3f}"
                f" (m g / (4 T_max) = {v.mass_kg:g} kg x {G_M_S2:g} / (4 x"
                f" {v.motor_max_thrust_n:g} N)), the log shows {measured:.3f}: check"
                " vehicle.mass_kg and vehicle.motor_max_thrust_n before trusting N*m offsets"
            )
    return predicted


def _check_battery(log: FlightLog, window: tuple[float, float]) -> None:
    """A hover on a browning-out battery (0 V, or a critical warning) is no trim evidence."""
    from quadtune.ulog.battery import battery_state

    b = battery_state(log, window)
    if b is not None and b.problem:
        raise NoFlightError(
            f"{log.path}: refusing the hover {window[0]:.2f}..{window[1]:.2f} s: {b.problem};"
            " the thrust and torque of a failing supply are not the vehicle's trim"
        )


def run_trim(
    log_path: Path | str,
    config_path: Path | str | None = None,
    overrides: Sequence[str] = (),
    options: TrimOptions | None = None,
) -> TrimResult:
    """Estimate the torque offsets and the hover thrust from the hover log at ``log_path``."""
    from quadtune.config import load_config
    from quadtune.resources import scenario_path

    options = options or TrimOptions()
    log_path = Path(log_path)
    if overrides and config_path is None:
        raise ConfigError("--set needs --config CONFIG (the scenario whose values it overrides)")
    scenario = None
    if config_path is not None:
        scenario = load_config(scenario_path(Path(config_path)), overrides)
    log = load_flight(log_path)
    warnings = list(log.warnings)
    method, reason = choose_method(log, options.method, scenario)
    if method == "A" and structural_marker() not in log.parameters:
        warnings.append(
            f"{log_path}: method A assumes the structural law flew this log, but it has no"
            f" {structural_marker()} parameter (a stock PX4 log?); its attitude error then says"
            " little about the torque offset: use --method B"
        )
    chosen, cands, window_source = pick_window(log, options)
    window = (chosen.t0_s, chosen.t1_s)
    _check_battery(log, window)

    if log.q_att is None or len(log.q_att) == 0:
        raise MissingTopicError(f"{log_path}: topic 'vehicle_attitude' (q) is missing")
    att_sel = in_window(log.q_att.t_s, window)
    att_t = log.q_att.t_s[att_sel]
    q_att = log.q_att.values[att_sel]
    q_ref = None
    if log.q_sp is not None and len(log.q_sp):
        q_ref = core_trim.hold(log.q_sp.t_s, log.q_sp.values, att_t)

    if method == "A":
        off = _method_a(log, scenario, att_t, q_att, q_ref, window, warnings)
    else:
        off = _method_b(log, scenario, window, warnings)
    hover = hover_thrust_in_window(log, window, warnings)
    px4 = px4_hover_thrust(log, window)
    predicted = _predicted_hover_thrust(scenario, hover, warnings, log_path)
    torque_t = torque = None
    if method == "B" and log.torque_sp_norm is not None:
        tsel = in_window(log.torque_sp_norm.t_s, window)
        torque_t, torque = log.torque_sp_norm.t_s[tsel], log.torque_sp_norm.values[tsel]

    return TrimResult(
        log_path=log_path,
        method=method,
        method_reason=reason,
        window_s=window,
        window_source=window_source,
        estimate=off.estimate,
        window_terms_frd_nm=off.window_terms_frd_nm,
        offset_norm=off.offset_norm,
        torque_scale_frd_nm=off.torque_scale_frd_nm,
        trim_flown_source=off.trim_flown_source,
        error_rad=off.error_rad,
        hover_thrust=hover,
        candidates=tuple(cands),
        chosen=chosen,
        sources=log.sources,
        warnings=tuple(warnings),
        config_path=None if config_path is None else Path(config_path),
        att_t_s=att_t,
        euler_rad=euler_from_quat(q_att),
        euler_ref_rad=None if q_ref is None else euler_from_quat(q_ref),
        hover_thrust_param=px4[0],
        hover_thrust_px4_estimate=px4[1],
        hover_thrust_predicted=predicted,
        torque_t_s=torque_t,
        torque_sp_norm=torque,
    )


@dataclass(frozen=True)
class TrimRun:
    """A trim estimate, the earlier log's estimate to compare with, and the config write."""

    result: TrimResult
    before: TrimResult | None = None  # --compare: the earlier log, for the plot
    written: WriteSummary | None = None
    plot_path: Path | None = None


def trim_log(
    log_path: Path | str,
    config_path: Path | str | None = None,
    overrides: Sequence[str] = (),
    options: TrimOptions | None = None,
    *,
    write_path: Path | str | None = None,
    compare_path: Path | str | None = None,
) -> TrimRun:
    """:func:`run_trim` on ``log_path`` and, with ``compare_path``, on an earlier log too.

    Without ``config_path`` the config to write doubles as the vehicle config (its mixer gives
    method B's N*m). Nothing is written here: the caller saves the plot, then calls
    :func:`store_trim`, so the plot is saved before the config is touched.
    """
    vehicle_config = config_path if config_path is not None else write_path
    result = run_trim(log_path, vehicle_config, overrides, options)
    before = None
    if compare_path is not None:
        opts = options or TrimOptions()
        before_opts = TrimOptions(method=opts.method, thresholds=opts.thresholds)
        before = run_trim(compare_path, vehicle_config, overrides, before_opts)
    return TrimRun(result, before)


def store_trim(
    run: TrimRun, write_path: Path | str, plot_path: Path | None = None, *, force: bool = False
) -> TrimRun:
    """Store ``run``'s offsets and hover thrust in the config ``write_path`` (``--write``).

    Axes whose correction is not significant (:attr:`TrimResult.significant`) keep the value
    the config has; ``force`` allows writing a read-only (0444) config.
    """
    result = run.result
    offset = result.offset_frd_nm
    hover = None if result.hover_thrust is None else float(result.hover_thrust.mean[0])
    torque = None
    sig = result.significant
    if offset is not None and sig is not None:
        x, y, z = (float(v) if ok else None for v, ok in zip(offset, sig, strict=True))
        torque = (x, y, z)
    written = write_trim(write_path, torque, hover, force=force)
    return dataclasses.replace(run, written=written, plot_path=plot_path)


#: Image formats ``--plot`` writes, by file suffix.
PLOT_FORMATS = ("png", "pdf", "svg")


def plot_file(path: Path) -> Path:
    """The file ``--plot PATH`` writes: PATH, with ``.png`` added when it has no suffix.

    A suffix other than :data:`PLOT_FORMATS` or a missing directory is a :class:`ConfigError`
    (checked before any work).
    """
    path = Path(path)
    if not path.suffix:
        path = path.with_name(path.name + ".png")
    if path.suffix.lower().lstrip(".") not in PLOT_FORMATS:
        raise ConfigError(f"--plot {path}: expected a .png, .pdf or .svg file, got {path.suffix!r}")
    if not path.parent.is_dir():
        raise ConfigError(f"--plot {path}: directory {path.parent} does not exist")
    check_writable(path, "plot", ConfigError)  # a regular file, in a directory we may write
    return path


def trim_and_store(
    log_path: Path | str,
    config_path: Path | str | None = None,
    overrides: Sequence[str] = (),
    options: TrimOptions | None = None,
    *,
    compare_path: Path | str | None = None,
    plot: Path | None = None,
    save_plot: Callable[[TrimRun, Path], Path] | None = None,
    write_path: Path | str | None = None,
    force: bool = False,
) -> TrimRun:
    """``trim``: the output paths checked before any work, the estimate (:func:`trim_log`),
    the plot saved (``save_plot(run, plot)``) before the config is touched, then the write
    (:func:`store_trim`)."""
    if compare_path is not None and plot is None:
        raise ConfigError(f"--compare {compare_path} needs --plot FILE.png to draw the comparison")
    if plot is not None:
        plot = plot_file(plot)
    if write_path is not None:
        check_config_writable(write_path, force=force)
    run = trim_log(
        log_path, config_path, overrides, options, write_path=write_path, compare_path=compare_path
    )
    if plot is not None:
        if save_plot is None:
            raise TypeError("trim_and_store: plot without save_plot")
        plot = save_plot(run, plot)
    if write_path is not None:
        return store_trim(run, write_path, plot, force=force)
    return dataclasses.replace(run, plot_path=plot)
