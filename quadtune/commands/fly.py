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
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path

from quadtune.commands.fly_flight import (
    Flight,
    FlyOptions,
    FlyResult,
    ParamChange,
    _Stop,
    mode_name,
    stop_signals,
)
from quadtune.core.errors import FLY_EXIT_CODES, ConfigError, VehicleStateError
from quadtune.core.offboard import OffboardLaw
from quadtune.core.params import Scenario
from quadtune.mavlink import offboard as ob

__all__ = ["FlyOptions", "FlyResult", "ParamChange", "fly", "run_flight"]

LinkFactory = Callable[[str], ob.OffboardLink]
LAND_WAIT_S = 60.0


def _armed(fl: Flight) -> bool:
    return fl.hb is not None and fl.hb.armed


def _offboard(fl: Flight) -> bool:
    return fl.hb is not None and fl.hb.main_mode == ob.PX4_MAIN_OFFBOARD


def _check_mode(fl: Flight, want: int, what: str) -> None:
    """Stop with ``mode_change`` if the vehicle is no longer in the mode we put it in."""
    assert fl.hb is not None
    if fl.hb.custom_mode != want:
        raise _Stop(
            "mode_change",
            f"vehicle switched to {mode_name(fl.hb)} {what} "
            "(pilot, ground station or PX4 failsafe)",
        )


def takeoff(fl: Flight, simulated: bool, evidence: str) -> None:
    """Arm, climb to ``takeoff_m`` on position setpoints in OFFBOARD, hold, then switch to HOLD."""
    h = fl.opts.takeoff_m
    assert h is not None
    if not simulated and not fl.opts.i_know_real:
        raise VehicleStateError(
            f"--takeoff: the vehicle does not look like a simulator ({evidence}); "
            "add --i-know-this-is-real to take off a real vehicle"
        )
    if not fl.wait(3.0, lambda: fl.pos is not None and fl.landed is not None):
        raise _Stop("engage_failed", "takeoff: no LOCAL_POSITION_NED / EXTENDED_SYS_STATE")
    assert fl.pos is not None and fl.hb is not None
    if fl.hb.armed and not fl.landed:
        fl.event("takeoff skipped: already airborne")
        return
    x, y, _ = fl.pos.pos_ned_m
    sp = ((x, y, -h), None, fl._yaw())

    def stream(_msg: ob.Incoming | None = None) -> bool:
        if fl.link.now() - fl.last_send >= 1.0 / 50.0:
            fl._send(None, sp)
        return False

    fl.event(f"takeoff to {h:g} m: streaming position setpoints")
    fl.wait(fl.s.offboard.pre_stream_s, stream)
    if not fl.set_mode(ob.PX4_MAIN_OFFBOARD, stream=stream):
        raise _Stop("engage_failed", "takeoff: OFFBOARD refused")
    want = fl.hb.custom_mode
    fl.link.send_command(ob.CMD_COMPONENT_ARM_DISARM, 1.0)
    if not fl.wait(3.0, lambda: stream() or _armed(fl)):
        raise _Stop("engage_failed", "takeoff: the vehicle did not arm")
    fl.event("armed, climbing")
    settled_since: list[float] = []

    def settled() -> bool:
        stream(None)
        _check_mode(fl, want, "during takeoff")
        p = fl.pos
        assert p is not None
        ok = abs(-p.pos_ned_m[2] - h) < 0.05 and math.hypot(*p.vel_ned_m_s) < 0.1
        if not ok:
            settled_since.clear()
        elif not settled_since:
            settled_since.append(fl.link.now())
        return bool(settled_since) and fl.link.now() - settled_since[0] >= 1.0

    if not fl.wait(30.0, settled):
        raise _Stop("engage_failed", f"takeoff: did not settle at {h:g} m within 30 s")
    if not fl.set_mode(ob.PX4_MAIN_AUTO, ob.PX4_SUB_LOITER, stream=stream):
        raise _Stop("engage_failed", "takeoff: HOLD refused after the climb")
    fl.event(f"takeoff done: holding at {h:g} m")


def engage(fl: Flight) -> None:
    """Stream the law's setpoints, then request OFFBOARD (or wait for the pilot to select it)."""
    assert fl.law is not None
    if not fl.wait(3.0, lambda: fl.pos is not None and fl.att is not None):
        raise _Stop("engage_failed", "no LOCAL_POSITION_NED and ATTITUDE_QUATERNION stream")
    assert fl.hb is not None
    mode = fl.hb.custom_mode
    flying_modes = (
        ob.px4_mode(ob.PX4_MAIN_POSCTL),
        ob.px4_mode(ob.PX4_MAIN_AUTO, ob.PX4_SUB_LOITER),
    )
    if not fl.opts.wait_for_pilot and (
        not fl.hb.armed or fl.landed is True or mode not in flying_modes
    ):
        raise _Stop(
            "engage_failed",
            f"the vehicle must be flying in POSCTL or HOLD (it is {mode_name(fl.hb)}, "
            f"armed={fl.hb.armed}, landed={fl.landed}); use --takeoff or --wait-for-pilot",
        )
    assert fl.pos is not None
    outside = fl.fence.breach(fl.pos.pos_ned_m)
    if outside is not None:
        raise _Stop("fence", f"outside the fence before engagement: {outside}")
    fl.law.engage(fl._yaw())

    def stream(msg: ob.Incoming | None) -> None:
        fl._check_signal()
        if isinstance(msg, ob.LocalPosition):
            fl.step(engaged=False)
        else:
            fl.resend_if_due()
        if fl.link.now() - fl.pos_t > fl.s.offboard.stream_timeout_s:
            raise _Stop("stream_lost", "position stream lost before engagement")

    fl.event(f"streaming setpoints for {fl.s.offboard.pre_stream_s:g} s before OFFBOARD")
    fl.step(engaged=False)  # the stream starts now, from the latest sample
    end = fl.link.now() + fl.s.offboard.pre_stream_s
    while fl.link.now() < end or fl.opts.wait_for_pilot:
        stream(fl.pump(0.005))
        if fl.opts.wait_for_pilot and _offboard(fl) and fl.link.now() >= end:
            break
        if not fl.opts.wait_for_pilot:
            _check_mode(fl, mode, "before engagement")
    if not fl.opts.wait_for_pilot and not fl.set_mode(ob.PX4_MAIN_OFFBOARD, stream=stream):
        raise _Stop("engage_failed", "OFFBOARD refused or not confirmed within 3 s")
    fl.law.reset()
    fl.engaged_at = fl.link.now()
    yaw_deg = fl.law.position.movement.yaw_deg
    fl.event(f"engaged: OFFBOARD, {fl.opts.baseline}, yaw held at {yaw_deg:.1f} deg")


def fly_engaged(fl: Flight) -> None:
    """The engaged loop; leaves only by raising :class:`_Stop`."""
    assert fl.law is not None and fl.hb is not None and fl.engaged_at is not None
    o = fl.s.offboard
    want = fl.hb.custom_mode
    duration = fl.opts.duration_s
    flying_law = fl.opts.baseline == "law"  # the baseline's limits are PX4's, not the law's
    while True:
        msg = fl.pump(0.005)
        now = fl.link.now()
        fl._check_signal()
        _check_mode(fl, want, "while engaged")
        if not fl.estimate_ok:
            raise _Stop("estimate_invalid", "the position estimate was flagged invalid")
        if isinstance(msg, ob.LocalPosition):
            fl.engaged_pos += 1
            breach = fl.fence.breach(msg.pos_ned_m)
            if breach is not None:
                raise _Stop("fence", f"left the fence: {breach}")
            fl.step(engaged=True)
            fl.engaged_sent += 1
            held = fl.law.limit_held(msg.time_boot_ms / 1000.0) if flying_law else None
            if held is not None:
                raise _Stop("limit", f"{held[0]} limit active for {held[1]:.2f} s")
        elif fl.last_cmd is not None and now - fl.last_send >= 1.0 / 50.0:
            fl.resend_if_due()
            fl.engaged_sent += 1
        if now - fl.pos_t > o.stream_timeout_s:
            raise _Stop("stream_lost", f"no position sample for {now - fl.pos_t:.3f} s")
        if duration is not None and now - fl.engaged_at >= duration:
            raise _Stop("duration", f"--duration {duration:g} s over")


def finish(fl: Flight, stop: _Stop) -> tuple[bool | None, bool | None]:
    """After a stop: HOLD unless someone else changed the mode; land if asked. Never raises."""
    fl.stopped = True
    hold: bool | None = None
    landed: bool | None = None
    try:
        if stop.reason != "mode_change" and _offboard(fl):
            hold = fl.set_mode(ob.PX4_MAIN_AUTO, ob.PX4_SUB_LOITER)
            fl.event("switched to HOLD" if hold else "HOLD not confirmed", 6 if hold else 3)
        may_land = fl.opts.land and stop.reason != "mode_change"
        if (
            may_land
            and fl.hb is not None
            and fl.hb.armed
            and fl.set_mode(ob.PX4_MAIN_AUTO, ob.PX4_SUB_LAND)
        ):
            fl.event("landing")
            landed = fl.wait(LAND_WAIT_S, lambda: fl.landed is True and not _armed(fl))
            fl.event("landed and disarmed" if landed else "landing not finished")
    except _Stop as again:
        fl.event(f"stop handling cut short: {again.detail}", 4)
    except OSError as exc:
        fl.event(f"stop handling failed: {exc}", 3)
    return hold, landed


def run_flight(fl: Flight) -> FlyResult:
    """Every phase on an open :class:`Flight`; the result of its stop."""
    simulated, evidence = False, "not checked"
    hover, source = math.nan, "not read"
    stop: _Stop
    try:
        fl.connect()
        hover, source = fl.hover_thrust()
        simulated, evidence = fl.simulator()
        lag, fl.lag_source = fl.inner_lag()
        fl.serve_params(hover)
        fl.law = OffboardLaw(fl.s, fl.curve, hover, lag)
        fl.event(f"hover thrust {hover:.3f} from {source}; simulator: {simulated} ({evidence})")
        fl.event(f"inner-loop lag predicted: {fl.law.lag_s:.3f} s from {fl.lag_source}")
        if fl.opts.takeoff_m is not None:
            takeoff(fl, simulated, evidence)
        engage(fl)
        fly_engaged(fl)
        raise AssertionError("the engaged loop returned")  # pragma: no cover
    except _Stop as st:
        stop = st
    t_stop, unix_stop = fl.t(), time.time()
    mode_at_stop = mode_name(fl.hb)
    fl.event(f"stop: {stop.reason}: {stop.detail}", 6 if stop.reason == "duration" else 4)
    hold, landed = finish(fl, stop)
    return _result(
        fl, stop, t_stop, unix_stop, mode_at_stop, hold, landed, hover, source, simulated, evidence
    )


def _result(
    fl: Flight,
    stop: _Stop,
    t_stop: float,
    unix_stop: float,
    mode: str,
    hold: bool | None,
    landed: bool | None,
    hover: float,
    source: str,
    simulated: bool,
    evidence: str,
) -> FlyResult:
    import numpy as np

    engaged_s = 0.0 if fl.engaged_at is None else max(0.0, t_stop - (fl.engaged_at - fl.t0))
    lat = np.array(fl.latencies) * 1e3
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
        setpoints_sent=fl.sent,
        setpoint_rate_hz=round(fl.engaged_sent / engaged_s, 2) if engaged_s > 0 else None,
        position_source=fl.s.offboard.position_source,
        position_rate_hz=round(fl.engaged_pos / engaged_s, 2) if engaged_s > 0 else None,
        latency_ms=latency,
        mode_at_stop=mode,
        hold_confirmed=hold,
        landed=landed,
        fence=fl.fence.as_dict(),
        limits={} if law is None else {k: c.as_dict() for k, c in law.position.limits.items()},
        param_changes=tuple(fl.changes),
        events=tuple(fl.events),
        ulog_path=str(fl.opts.ulog_path) if fl.opts.ulog_path else None,
    )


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
    on_event: Callable[[str], None] | None = None,
) -> FlyResult:
    """Load ``config``, fly it on the vehicle at ``url`` and write fly's ULog."""
    from dataclasses import replace

    from quadtune.config import load_config, scenario_to_yaml
    from quadtune.resources import scenario_path
    from quadtune.ulog.fly_log import write_fly_ulog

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
            if fl.param_link is not None:
                fl.param_link.close()
    write_fly_ulog(path, fl.rec, fl.s, fl.curve, scenario_to_yaml(fl.s))
    return result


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
