"""``quadtune fly``: the position law on PX4 in OFFBOARD mode, over MAVLink.

Phases: connect (the autopilot's heartbeat; stream rates requested; hover thrust and the
simulator check read as parameters; the TRJ_* parameters served as component 191), optional
``--takeoff`` (only against a simulator unless ``i_know_real``), engagement (setpoints stream
``offboard.pre_stream_s`` first, then OFFBOARD is requested, or the pilot switches with
``wait_for_pilot``), the engaged loop (one SET_ATTITUDE_TARGET per LOCAL_POSITION_NED sample,
re-sent so that at least 50 Hz go out), and the stop.

Safety rules: a mode change by anyone else ends the flight at once: nothing more is sent and
OFFBOARD is never requested again. Every other stop switches the vehicle to HOLD
(AUTO_LOITER) first. Each stop has a reason, a time and an exit code
(:data:`quadtune.core.errors.FLY_EXIT_CODES`). The command never prints.

The flight's state on the link, its parameters, setpoints and mode requests are
:mod:`quadtune.offboard`'s; this module holds the phases and the stop.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from quadtune.core.errors import FLY_EXIT_CODES, ConfigError, VehicleStateError
from quadtune.core.offboard import OffboardLaw
from quadtune.core.params import Scenario
from quadtune.mavlink import offboard as ob
from quadtune.offboard import vehicle_params
from quadtune.offboard.flight import Flight, FlyOptions
from quadtune.offboard.modes import mode_name, mode_name_of
from quadtune.offboard.param_service import ParamChange
from quadtune.offboard.stop import FlightStop, stop_signals

__all__ = ["FlyResult", "fly", "run_flight"]

LinkFactory = Callable[[str], ob.OffboardLink]
LAND_WAIT_S = 60.0
#: A hand-over mode must show in the heartbeat within this (s), else the next one is asked.
HANDOVER_CONFIRM_S = 1.0


@dataclass(frozen=True)
class FlyResult:
    """Everything the JSON document and the text summary show."""

    url: str
    stop_reason: str
    stop_detail: str
    exit_code: int
    stop_t_s: float  # seconds since fly started
    stop_unix_s: float  # wall clock when the stop was noticed
    engaged_s: float
    engaged_at_s: float | None
    baseline: str
    hover_thrust: float
    hover_thrust_source: str
    hover_thrust_estimate: float | None
    lag_s: float | None
    lag_source: str
    gains_at_stop: dict[str, float]
    simulator: bool
    simulator_evidence: str
    setpoints_sent: int
    setpoint_rate_hz: float | None
    position_source: str
    position_rate_hz: float | None
    latency_ms: dict[str, float]
    mode_at_stop: str
    hold_confirmed: bool | None
    on_stop: dict[str, Any]
    landed: bool | None
    fence: dict[str, list[float]]
    limits: dict[str, dict[str, Any]]
    param_changes: tuple[ParamChange, ...]
    events: tuple[tuple[float, str], ...]
    ulog_path: str | None
    tracking: dict[str, Any] = field(default_factory=dict)


def _armed(fl: Flight) -> bool:
    return fl.vehicle.armed


def _offboard(fl: Flight) -> bool:
    return fl.vehicle.hb is not None and fl.vehicle.hb.main_mode == ob.PX4_MAIN_OFFBOARD


def _check_mode(fl: Flight, want: int, what: str) -> None:
    """Stop with ``mode_change`` if the vehicle is no longer in the mode we put it in."""
    assert fl.vehicle.hb is not None
    if fl.vehicle.hb.custom_mode != want:
        raise FlightStop(
            "mode_change",
            f"vehicle switched to {mode_name(fl.vehicle.hb)} {what} "
            "(pilot, ground station or PX4 failsafe)",
        )


ARM_TIMEOUT_S = 30.0  # PX4 refuses to arm until its preflight checks pass (EKF settling)
TAKEOFF_SETTLE_S = 30.0
SETTLE_HOLD_S = 1.0


def _arm(fl: Flight, stream: Callable[[], object], want: int) -> None:
    """Arm, re-asking every second while PX4's preflight checks refuse (an EKF still settling
    after boot), for at most :data:`ARM_TIMEOUT_S`."""
    end = fl.link.now() + ARM_TIMEOUT_S
    refusals = 0

    def streaming(until: Callable[[], bool]) -> Callable[[], bool]:
        def check() -> bool:
            stream()
            _check_mode(fl, want, "before arming")
            return until()

        return check

    def answered() -> bool:
        return _armed(fl) or fl.vehicle.acks.get(ob.CMD_COMPONENT_ARM_DISARM, 0) not in (0, 5)

    while fl.link.now() < end:
        fl.vehicle.acks.pop(ob.CMD_COMPONENT_ARM_DISARM, None)
        fl.link.send_command(ob.CMD_COMPONENT_ARM_DISARM, 1.0)
        fl.vehicle.wait(1.0, streaming(answered))
        if _armed(fl):
            return
        if ob.CMD_COMPONENT_ARM_DISARM in fl.vehicle.acks:  # refused: give the checks a second
            refusals += 1
            if fl.vehicle.wait(1.0, streaming(lambda: _armed(fl))):
                return
    raise FlightStop(
        "engage_failed",
        f"takeoff: the vehicle did not arm within {ARM_TIMEOUT_S:g} s "
        f"({refusals} refusal(s); PX4's preflight checks say why on its console)",
    )


def takeoff(fl: Flight, simulated: bool, evidence: str) -> None:
    """Arm and climb to ``takeoff_m`` on position setpoints in OFFBOARD, as stock PX4 users do,
    until the estimate has settled there; the vehicle stays in OFFBOARD for :func:`engage`.

    "Settled" is judged against the estimate's own noise (:func:`settle_check`): the mean over
    the last second within the estimator's reported accuracy or twice its measured wander.
    """
    from quadtune.core.offboard import settle_check

    h = fl.opts.takeoff_m
    assert h is not None
    if not simulated and not fl.opts.i_know_real:
        raise VehicleStateError(
            f"--takeoff: the vehicle does not look like a simulator ({evidence}); "
            "add --i-know-this-is-real to take off a real vehicle"
        )
    if not fl.vehicle.wait(
        3.0, lambda: fl.vehicle.pos is not None and fl.vehicle.landed is not None
    ):
        raise FlightStop("engage_failed", "takeoff: no LOCAL_POSITION_NED / EXTENDED_SYS_STATE")
    assert fl.vehicle.pos is not None and fl.vehicle.hb is not None
    if fl.vehicle.hb.armed and not fl.vehicle.landed:
        fl.event("takeoff skipped: already airborne")
        return
    x, y, _ = fl.vehicle.pos.pos_ned_m
    target = (x, y, -h)
    sp = (target, None, fl.vehicle.yaw_rad())

    def stream(_msg: ob.Incoming | None = None) -> bool:
        if fl.setpoints.due():
            fl.setpoints.send(None, sp)
        return False

    fl.event(f"takeoff to {h:g} m: streaming position setpoints")
    fl.vehicle.wait(fl.s.offboard.pre_stream_s, stream)
    if not fl.set_mode(ob.PX4_MAIN_OFFBOARD, stream=stream, retry_refused=True):
        raise FlightStop("engage_failed", "takeoff: OFFBOARD refused")
    want = fl.vehicle.hb.custom_mode
    _arm(fl, stream, want)
    fl.event("armed, climbing in OFFBOARD")
    window: list[tuple[float, tuple[float, float, float], tuple[float, float, float]]] = []
    last = [fl.vehicle.pos_count]

    def settled() -> bool:
        stream(None)
        _check_mode(fl, want, "during takeoff")
        p = fl.vehicle.pos
        assert p is not None
        if fl.vehicle.pos_count != last[0]:
            last[0] = fl.vehicle.pos_count
            window.append((fl.link.now(), p.pos_ned_m, p.vel_ned_m_s))
        while window and window[-1][0] - window[0][0] > SETTLE_HOLD_S:
            window.pop(0)
        if not window or window[-1][0] - window[0][0] < 0.9 * SETTLE_HOLD_S:
            return False
        return settle_check(window, target, *fl.vehicle.accuracy_m).settled

    if not fl.vehicle.wait(TAKEOFF_SETTLE_S, settled):
        check = settle_check(window, target, *fl.vehicle.accuracy_m)
        raise FlightStop(
            "engage_failed",
            f"takeoff: did not settle at {h:g} m within {TAKEOFF_SETTLE_S:g} s "
            f"({check.describe()})",
        )
    check = settle_check(window, target, *fl.vehicle.accuracy_m)
    fl.took_off = True
    fl.event(f"takeoff done: holding at {h:g} m in OFFBOARD ({check.describe()})")


def engage(fl: Flight) -> None:
    """Stream the law's setpoints, then request OFFBOARD (or wait for the pilot to select it)."""
    assert fl.law is not None
    if not fl.vehicle.wait(3.0, lambda: fl.vehicle.pos is not None and fl.vehicle.att is not None):
        raise FlightStop("engage_failed", "no LOCAL_POSITION_NED and ATTITUDE_QUATERNION stream")
    assert fl.vehicle.hb is not None
    if fl.took_off:
        _engage_from_takeoff(fl)
        return
    mode = fl.vehicle.hb.custom_mode
    flying_modes = (
        ob.px4_mode(ob.PX4_MAIN_POSCTL),
        ob.px4_mode(ob.PX4_MAIN_AUTO, ob.PX4_SUB_LOITER),
    )
    if not fl.opts.wait_for_pilot and (
        not fl.vehicle.hb.armed or fl.vehicle.landed is True or mode not in flying_modes
    ):
        raise FlightStop(
            "engage_failed",
            f"the vehicle must be flying in POSCTL or HOLD (it is {mode_name(fl.vehicle.hb)}, "
            f"armed={fl.vehicle.hb.armed}, landed={fl.vehicle.landed}); "
            "use --takeoff or --wait-for-pilot",
        )
    assert fl.vehicle.pos is not None
    outside = fl.fence.breach(fl.vehicle.pos.pos_ned_m)
    if outside is not None:
        raise FlightStop("fence", f"outside the fence before engagement: {outside}")
    fl.law.engage(fl.vehicle.yaw_rad())

    def stream(msg: ob.Incoming | None) -> None:
        fl.vehicle.check_signal()
        if isinstance(msg, ob.LocalPosition):
            fl.step(engaged=False)
        else:
            fl.setpoints.resend_if_due()
        if fl.link.now() - fl.vehicle.pos_t > fl.s.offboard.stream_timeout_s:
            raise FlightStop("stream_lost", "position stream lost before engagement")

    fl.event(f"streaming setpoints for {fl.s.offboard.pre_stream_s:g} s before OFFBOARD")
    fl.step(engaged=False)  # the stream starts now, from the latest sample
    end = fl.link.now() + fl.s.offboard.pre_stream_s
    while fl.link.now() < end or fl.opts.wait_for_pilot:
        stream(fl.vehicle.pump(0.005))
        if fl.opts.wait_for_pilot and _offboard(fl) and fl.link.now() >= end:
            break
        if not fl.opts.wait_for_pilot:
            _check_mode(fl, mode, "before engagement")
    if not fl.opts.wait_for_pilot and not fl.set_mode(
        ob.PX4_MAIN_OFFBOARD, stream=stream, retry_refused=True
    ):
        raise FlightStop(
            "engage_failed",
            f"OFFBOARD refused or not confirmed within {fl.s.offboard.mode_confirm_s:g} s",
        )
    fl.law.reset()
    fl.mark_engaged()
    yaw_deg = fl.law.position.movement.yaw_deg
    fl.event(f"engaged: OFFBOARD, {fl.opts.baseline}, yaw held at {yaw_deg:.1f} deg")


def _engage_from_takeoff(fl: Flight) -> None:
    """After our own take-off the vehicle is already in OFFBOARD on our position setpoints:
    the law's setpoints replace them in the same stream, with no mode change."""
    assert fl.law is not None and fl.vehicle.hb is not None and fl.vehicle.pos is not None
    _check_mode(fl, ob.px4_mode(ob.PX4_MAIN_OFFBOARD), "after the takeoff")
    outside = fl.fence.breach(fl.vehicle.pos.pos_ned_m)
    if outside is not None:
        raise FlightStop("fence", f"outside the fence before engagement: {outside}")
    fl.law.engage(fl.vehicle.yaw_rad())
    fl.law.reset()
    fl.step(engaged=False)
    fl.mark_engaged()
    yaw_deg = fl.law.position.movement.yaw_deg
    fl.event(
        f"engaged: OFFBOARD since the takeoff, {fl.opts.baseline} setpoints, "
        f"yaw held at {yaw_deg:.1f} deg"
    )


def fly_engaged(fl: Flight) -> None:
    """The engaged loop; leaves only by raising :class:`FlightStop`."""
    assert fl.law is not None and fl.vehicle.hb is not None and fl.engaged_at is not None
    o = fl.s.offboard
    want = fl.vehicle.hb.custom_mode
    duration = fl.opts.duration_s
    flying_law = fl.opts.baseline == "law"  # the baseline's limits are PX4's, not the law's
    while True:
        msg = fl.vehicle.pump(0.005)
        now = fl.link.now()
        fl.vehicle.check_signal()
        _check_mode(fl, want, "while engaged")
        if not fl.vehicle.estimate_ok:
            raise FlightStop(
                "estimate_invalid",
                f"the position estimate was flagged invalid ({fl.vehicle.estimate_detail})",
            )
        if isinstance(msg, ob.LocalPosition):
            fl.engaged_pos += 1
            breach = fl.fence.breach(msg.pos_ned_m)
            if breach is not None:
                raise FlightStop("fence", f"left the fence: {breach}")
            fl.step(engaged=True)
            fl.engaged_sent += 1
            held = fl.law.limit_held(msg.time_boot_ms / 1000.0) if flying_law else None
            if held is not None:
                raise FlightStop("limit", f"{held[0]} limit active for {held[1]:.2f} s")
        elif fl.setpoints.last_cmd is not None and now - fl.setpoints.last_send >= 1.0 / 50.0:
            fl.setpoints.resend_if_due()
            fl.engaged_sent += 1
        if now - fl.vehicle.pos_t > o.stream_timeout_s:
            raise FlightStop(
                "stream_lost", f"no position sample for {now - fl.vehicle.pos_t:.3f} s"
            )
        if duration is not None and now - fl.engaged_at >= duration:
            raise FlightStop("duration", f"--duration {duration:g} s over")


#: What ``--on-stop`` asks PX4 for, in order, until one is granted.
HANDOVER_ORDER: dict[str, tuple[tuple[int, int], ...]] = {
    "hold": ((ob.PX4_MAIN_AUTO, ob.PX4_SUB_LOITER), (ob.PX4_MAIN_AUTO, ob.PX4_SUB_LAND)),
    "land": ((ob.PX4_MAIN_AUTO, ob.PX4_SUB_LAND),),
    "none": (),
}


def hand_over(fl: Flight, stop: FlightStop) -> dict[str, object]:
    """Give the vehicle to a mode PX4 grants now; afterwards nothing is ever streamed again.

    A mode change by someone else gets nothing (the vehicle is theirs). Otherwise the modes of
    ``--on-stop`` are asked in turn (HOLD, and AUTO_LAND if HOLD is refused), each confirmed
    from the heartbeat; while asking, a position setpoint at the stop position keeps OFFBOARD
    fed (no setpoint if the estimate is invalid), so the last setpoint goes out when PX4 shows
    the new mode. ``--on-stop none`` stops the stream at once: PX4's off-board-loss failsafe
    decides after COM_OF_LOSS_T.
    """
    report: dict[str, object] = {"asked": fl.opts.on_stop, "requests": [], "granted": None}
    requests: list[dict[str, object]] = []
    report["requests"] = requests
    if stop.reason == "mode_change" or not _offboard(fl):
        fl.setpoints.stopped = True
        report["granted"] = mode_name(fl.vehicle.hb)
        report["note"] = "not in OFFBOARD at the stop: nothing sent"
        return report
    brake = None
    if fl.vehicle.pos is not None and stop.reason != "estimate_invalid":
        brake = (fl.vehicle.pos.pos_ned_m, (0.0, 0.0, 0.0), fl.vehicle.yaw_rad())

    def stream(_msg: ob.Incoming | None) -> None:
        if brake is not None and fl.setpoints.due():
            fl.setpoints.send(None, brake)

    try:
        for main, sub in HANDOVER_ORDER[fl.opts.on_stop]:
            name = mode_name_of(main, sub)
            ok = fl.set_mode(main, sub, stream=stream, confirm_s=HANDOVER_CONFIRM_S)
            requests.append({"mode": name, "granted": ok, "ack": fl.modes.last_ack})
            fl.event(f"hand-over: {name} {'granted' if ok else 'refused'}", 6 if ok else 4)
            if ok:
                report["granted"] = name
                break
    finally:
        fl.setpoints.stopped = True  # the last setpoint has gone out
        report["last_setpoint_t_s"] = round(fl.setpoints.last_send - fl.t0, 4)
    if report["granted"] is None:
        report["note"] = (
            "no hand-over mode granted: PX4's off-board-loss failsafe decides after COM_OF_LOSS_T"
        )
    return report


def finish(fl: Flight, stop: FlightStop) -> tuple[dict[str, object], bool | None]:
    """After a stop: the hand-over, then landing with ``--land``. Never raises.

    A second SIGINT/SIGTERM during the landing wait cuts it short (the first one is the stop).
    """
    fl.flag.pop("signal", None)
    report: dict[str, object] = {"asked": fl.opts.on_stop, "requests": [], "granted": None}
    landed: bool | None = None
    try:
        report = hand_over(fl, stop)
        may_land = fl.opts.land and stop.reason != "mode_change"
        granted = report.get("granted")
        hold_then_land = may_land and _armed(fl) and granted == "AUTO_LOITER"
        if hold_then_land and fl.set_mode(ob.PX4_MAIN_AUTO, ob.PX4_SUB_LAND):
            granted = "AUTO_LAND"
        if may_land and _armed(fl) and granted == "AUTO_LAND":
            fl.event("landing")
            landed = fl.vehicle.wait(
                LAND_WAIT_S, lambda: fl.vehicle.landed is True and not _armed(fl)
            )
            fl.event("landed and disarmed" if landed else "landing not finished")
    except FlightStop as again:
        fl.setpoints.stopped = True
        fl.event(f"stop handling cut short: {again.detail}", 4)
    except OSError as exc:
        fl.setpoints.stopped = True
        fl.event(f"stop handling failed: {exc}", 3)
    return report, landed


def run_flight(fl: Flight) -> FlyResult:
    """Every phase on an open :class:`Flight`; the result of its stop."""
    simulated, evidence = False, "not checked"
    hover, source = math.nan, "not read"
    stop: FlightStop
    try:
        fl.connect()
        hover, source = vehicle_params.hover_thrust(fl.vehicle, fl.s)
        simulated, evidence = vehicle_params.simulator(fl.vehicle)
        lag, fl.lag_source = vehicle_params.inner_lag(fl.vehicle, fl.s)
        fl.serve_params(hover)
        fl.law = OffboardLaw(fl.s, fl.curve, hover, lag)
        fl.event(f"hover thrust {hover:.3f} from {source}; simulator: {simulated} ({evidence})")
        fl.event(f"inner-loop lag predicted: {fl.law.lag_s:.3f} s from {fl.lag_source}")
        if fl.opts.takeoff_m is not None:
            takeoff(fl, simulated, evidence)
        engage(fl)
        fly_engaged(fl)
        raise AssertionError("the engaged loop returned")  # pragma: no cover
    except FlightStop as st:
        stop = st
    t_stop, unix_stop = fl.t(), time.time()
    mode_at_stop = mode_name(fl.vehicle.hb)
    fl.event(f"stop: {stop.reason}: {stop.detail}", 6 if stop.reason == "duration" else 4)
    handover, landed = finish(fl, stop)
    return _result(
        fl,
        stop,
        t_stop,
        unix_stop,
        mode_at_stop,
        handover,
        landed,
        hover,
        source,
        simulated,
        evidence,
    )


def _result(
    fl: Flight,
    stop: FlightStop,
    t_stop: float,
    unix_stop: float,
    mode: str,
    handover: dict[str, object],
    landed: bool | None,
    hover: float,
    source: str,
    simulated: bool,
    evidence: str,
) -> FlyResult:
    import numpy as np

    engaged_s = 0.0 if fl.engaged_at is None else max(0.0, t_stop - (fl.engaged_at - fl.t0))
    lat = np.array(fl.setpoints.latencies) * 1e3
    latency = (
        {
            k: round(float(np.percentile(lat, q)), 4)
            for k, q in (("p50", 50), ("p99", 99), ("max", 100))
        }
        if lat.size
        else {}
    )
    law = fl.law
    return FlyResult(
        url=fl.url,
        stop_reason=stop.reason,
        stop_detail=stop.detail,
        exit_code=FLY_EXIT_CODES[stop.reason],
        stop_t_s=round(t_stop, 4),
        stop_unix_s=unix_stop,
        engaged_s=round(engaged_s, 4),
        engaged_at_s=None if fl.engaged_at is None else round(fl.engaged_at - fl.t0, 4),
        baseline=fl.opts.baseline,
        hover_thrust=hover,
        hover_thrust_source=source,
        hover_thrust_estimate=None if law is None else round(law.hover_thrust_estimate(), 4),
        lag_s=None if law is None else round(law.lag_s, 4),
        lag_source=fl.lag_source,
        gains_at_stop={} if law is None else dict(vars(law.position.gains)),
        simulator=simulated,
        simulator_evidence=evidence,
        setpoints_sent=fl.setpoints.sent,
        setpoint_rate_hz=round(fl.engaged_sent / engaged_s, 2) if engaged_s > 0 else None,
        position_source=fl.s.offboard.position_source,
        position_rate_hz=round(fl.engaged_pos / engaged_s, 2) if engaged_s > 0 else None,
        latency_ms=latency,
        mode_at_stop=mode,
        hold_confirmed=handover.get("granted") == "AUTO_LOITER" if handover["requests"] else None,
        on_stop=handover,
        landed=landed,
        fence=fl.fence.as_dict(),
        limits={} if law is None else {k: c.as_dict() for k, c in law.position.limits.items()},
        param_changes=tuple(fl.params.changes),
        events=tuple(fl.events),
        ulog_path=str(fl.opts.ulog_path) if fl.opts.ulog_path else None,
        tracking=flight_tracking(fl),
    )


def flight_tracking(fl: Flight) -> dict[str, object]:
    """Tracking of the engaged flight by the vehicle's own estimate (the samples the law
    flew on), against the configured curve: ``engaged`` over the whole engaged time and
    ``steady`` from ``offboard.steady_after_s`` after engagement (at most half of it) to the
    stop. Definitions: :func:`quadtune.core.metrics.window_summary`."""
    import numpy as np

    from quadtune.core.metrics import tracking_errors, window_summary
    from quadtune.core.movement import MovementField

    rows = [r for r in fl.rec.law if r[-1] == 1.0]
    if fl.engaged_at is None or len(rows) < 2:
        return {}
    a = np.asarray(rows, dtype=float)
    t = a[:, 0] - fl.t0
    err = tracking_errors(t, a[:, 1:4], a[:, 4:7], fl.curve, fl.s.movement)
    t0, t1 = float(t[0]), float(t[-1])
    steady0 = t0 + min(fl.s.offboard.steady_after_s, (t1 - t0) / 2.0)
    _, v_ref = MovementField(fl.s.movement).refs(a[:, 1], a[:, 2])
    return {
        "source": "estimate (the position samples the law flew on)",
        "v_ref_m_s": fl.s.movement.v_ref_m_s,
        "engaged": window_summary(err, v_ref, t0, t1),
        "steady": window_summary(err, v_ref, steady0, t1),
    }


def default_ulog_path(config: Path) -> Path:
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    return Path("logs") / config.stem / f"fly-{stamp}.ulg"


def _check_out(path: Path) -> None:
    if path.is_dir():
        raise ConfigError(f"--ulog {path}: expected a file path, found a directory")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--ulog {path}: cannot create its directory ({exc})") from None
    if not path.parent.is_dir() or not _writable(path.parent):
        raise ConfigError(f"--ulog {path}: directory {path.parent} is not writable")


def _writable(d: Path) -> bool:
    import os

    return os.access(d, os.W_OK)


def fly(
    config: Path | str,
    url: str,
    opts: FlyOptions,
    overrides: Sequence[str] = (),
    link_factory: LinkFactory | None = None,
    on_event: Callable[[str, int], None] | None = None,
) -> FlyResult:
    """Load ``config``, fly it on the vehicle at ``url`` and write fly's ULog."""
    from dataclasses import replace

    from quadtune.config import load_config, scenario_to_yaml
    from quadtune.resources import scenario_path
    from quadtune.ulog.fly_log import write_fly_ulog

    _check_choices(opts)
    config = scenario_path(Path(config))
    scenario: Scenario = load_config(config, overrides=tuple(overrides))
    _check_options(opts, scenario)
    path = opts.ulog_path or default_ulog_path(config)
    _check_out(path)
    opts = replace(opts, ulog_path=path)
    if link_factory is None:
        from quadtune.mavlink.offboard import MavutilOffboardLink

        link_factory = MavutilOffboardLink
    flag: dict[str, str] = {}
    with stop_signals(flag):
        link = link_factory(url)
        fl = Flight(scenario, link, opts, url, on_event, flag)
        try:
            result = run_flight(fl)
        finally:
            link.close()
            if fl.vehicle.param_link is not None:
                fl.vehicle.param_link.close()
    write_fly_ulog(path, fl.rec, fl.s, fl.curve, scenario_to_yaml(fl.s))
    return result


def _check_choices(opts: FlyOptions) -> None:
    """``--baseline`` and ``--on-stop`` are one of their words (before the config is read)."""
    if opts.baseline not in ("law", "px4-position"):
        raise ConfigError(f"--baseline: expected law or px4-position, got {opts.baseline!r}")
    if opts.on_stop not in ("hold", "land", "none"):
        raise ConfigError(f"--on-stop: expected hold, land or none, got {opts.on_stop!r}")


def _check_options(opts: FlyOptions, s: Scenario) -> None:
    if s.controller.type != "structural":
        raise ConfigError(
            f"controller.type: fly flies the structural law only, got {s.controller.type!r}"
        )
    if opts.duration_s is not None and not opts.duration_s > 0:
        raise ConfigError(f"--duration: expected seconds > 0, got {opts.duration_s:g}")
    lo, hi = s.offboard.fence_height_m
    if opts.takeoff_m is not None and not lo < opts.takeoff_m < hi:
        raise ConfigError(
            f"--takeoff {opts.takeoff_m:g}: expected a height inside offboard.fence_height_m "
            f"({lo:g}, {hi:g}) m"
        )
    if opts.takeoff_m is not None and opts.wait_for_pilot:
        raise ConfigError("--takeoff and --wait-for-pilot: choose one")
