"""The state of one ``fly`` run: vehicle state from the stream, parameters, sending.

:class:`Flight` owns the link: :meth:`Flight.pump` receives one message and updates what is
known about the vehicle (heartbeat mode and arming, position, attitude, landed state, estimator
flags, acks, parameter values) and applies accepted parameter changes to the law;
:meth:`Flight.step` turns the latest position sample into one setpoint. The phases that use it
are in :mod:`quadtune.commands.fly`.
"""

from __future__ import annotations

import math
import signal
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from quadtune.core.errors import LinkTimeout, VehicleStateError
from quadtune.core.frames import euler_from_quat_s
from quadtune.core.offboard import Fence, OffboardCommand, OffboardLaw
from quadtune.core.params import Scenario
from quadtune.mavlink import offboard as ob
from quadtune.mavlink.link import ParamValue
from quadtune.mavlink.params import decode
from quadtune.ulog.fly_log import FlightRecord, law_row

Baseline = Literal["law", "px4-position"]
OnStop = Literal["hold", "land", "none"]
MIN_SETPOINT_RATE_HZ = 50.0
#: A hand-over mode must show in the heartbeat within this (s), else the next one is asked.
HANDOVER_CONFIRM_S = 1.0


@dataclass(frozen=True)
class FlyOptions:
    """Switches of ``quadtune fly`` (times in s, heights in m above the local origin)."""

    takeoff_m: float | None = None
    duration_s: float | None = None
    wait_for_pilot: bool = False
    i_know_real: bool = False
    land: bool = False
    on_stop: OnStop = "hold"
    baseline: Baseline = "law"
    ulog_path: Path | None = None
    connect_timeout_s: float = 10.0
    map_path: Path | None = None
    serve_url: str | None = None  # a second link for parameter clients


@dataclass(frozen=True)
class ParamChange:
    """An accepted PARAM_SET (t_s on the adapter clock since start) or a refused one."""

    t_s: float
    name: str
    old: float
    new: float
    accepted: bool
    reason: str = ""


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


class _Stop(Exception):
    """Raised inside the flight to leave it with a reason."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(detail)
        self.reason, self.detail = reason, detail


@contextmanager
def stop_signals(flag: dict[str, str]) -> Iterator[None]:
    """SIGINT/SIGTERM set ``flag['signal']`` instead of raising (main thread only)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, _frame: Any) -> None:
        flag["signal"] = signal.Signals(signum).name

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


class Flight:
    """One ``fly`` run on an :class:`~quadtune.mavlink.offboard.OffboardLink`."""

    def __init__(
        self,
        scenario: Scenario,
        link: ob.OffboardLink,
        opts: FlyOptions,
        url: str = "",
        on_event: Callable[[str, int], None] | None = None,
        stop_flag: dict[str, str] | None = None,
    ) -> None:
        from quadtune.core.trajectory import build_curve

        self.s = scenario
        self.link = link
        self.opts = opts
        self.url = url
        self.on_event = on_event or (lambda _m, _level: None)
        self.flag = stop_flag if stop_flag is not None else {}
        self.curve = build_curve(scenario.trajectory, scenario.initial.pos_ned_m[:2])
        self.fence = Fence.from_scenario(scenario)
        self.t0 = link.now()
        self.rec = FlightRecord(self.t0, time.time())
        self.hb: ob.VehicleHeartbeat | None = None
        self.pos: ob.LocalPosition | None = None
        self.pos_t = -math.inf
        self.att: ob.AttitudeQuat | None = None
        self.landed: bool | None = None
        self.estimate_ok = True
        self.estimate_detail = ""
        self.accuracy_m = (math.nan, math.nan)  # the estimator's horizontal, vertical 1-sigma
        self.took_off = False  # True once our own --takeoff left the vehicle in OFFBOARD
        self.acks: dict[int, int] = {}
        self.params: dict[str, ParamValue] = {}
        self.law: OffboardLaw | None = None
        self.server: Any = None
        self.pending: list[ParamChange] = []
        self.changes: list[ParamChange] = []
        self.events: list[tuple[float, str]] = []
        self.sent = 0
        self.engaged_sent = 0
        self.engaged_pos = 0
        self.stopped = False
        self.engaged_at: float | None = None
        self.last_cmd: OffboardCommand | None = None
        self.last_send = -math.inf
        self.last_own_hb = -math.inf
        self.latencies: list[float] = []
        self.pos_count = 0
        self.our_mode_request: int | None = None
        self.last_mode_ack: int | None = None
        self.param_link: Any = None
        self.lag_source = "not read"

    # --- small helpers -----------------------------------------------------------------------

    def t(self) -> float:
        return self.link.now() - self.t0

    def event(self, text: str, level: int = 6) -> None:
        t = self.t()
        self.events.append((round(t, 4), text))
        self.rec.log(self.link.now(), text, level)
        self.on_event(f"{t:8.3f} s  {text}", level)

    def pump(self, timeout_s: float) -> ob.Incoming | None:
        """Receive one message (or time out) and update the vehicle state from it."""
        now = self.link.now()
        if now - self.last_own_hb >= 1.0:
            armed = self.hb is not None and self.hb.armed
            self.link.send_heartbeat(armed)
            if self.param_link is not None:
                self.param_link.send_heartbeat(armed)
            self.last_own_hb = now
        if self.param_link is not None:
            self.param_link.poll()
        msg = self.link.recv(timeout_s)
        now = self.link.now()
        if isinstance(msg, ob.VehicleHeartbeat):
            if self.hb is None or (msg.system, msg.component) == (
                self.hb.system,
                self.hb.component,
            ):
                if self.hb is None or (msg.custom_mode, msg.armed) != (
                    self.hb.custom_mode,
                    self.hb.armed,
                ):
                    nav = msg.nav_state
                    self.rec.status.append((now, 255 if nav is None else nav, int(msg.armed)))
                self.hb = msg
        elif isinstance(msg, ob.ModeReport):
            hb = self.hb
            ours = hb is not None and (msg.system, msg.component) == (hb.system, hb.component)
            if ours and hb is not None and msg.custom_mode != hb.custom_mode:
                self.hb = replace(hb, custom_mode=msg.custom_mode)
                nav = self.hb.nav_state
                self.rec.status.append((now, 255 if nav is None else nav, int(hb.armed)))
        elif isinstance(msg, ob.LocalPosition):
            if msg.source != self.s.offboard.position_source:
                return None  # the other position message: not the one fly flies on
            self.pos, self.pos_t = msg, now
            self.pos_count += 1
            if not (msg.finite and msg.valid):
                self.estimate_ok = False
                self.estimate_detail = f"{msg.source} not finite or flagged invalid"
        elif isinstance(msg, ob.AttitudeQuat):
            self.att = msg
            self.rec.attitude.append((now, *msg.q_ned_frd))
        elif isinstance(msg, ob.ExtendedState):
            landed = msg.landed_state == ob.LANDED_ON_GROUND
            if landed != self.landed:
                self.rec.landed.append((now, int(landed)))
            self.landed = landed
        elif isinstance(msg, ob.EstimatorStatus):
            # the latest status decides (PX4 lacks position flags on the ground after boot);
            # a bad sample while engaged stops the flight, so nothing is forgiven there
            if not msg.valid and self.estimate_ok:
                self.estimate_detail = f"ESTIMATOR_STATUS flags {msg.flags:#x}"
            self.estimate_ok = msg.valid or (self.engaged_at is not None and not self.estimate_ok)
            self.accuracy_m = (msg.pos_horiz_accuracy_m, msg.pos_vert_accuracy_m)
        elif isinstance(msg, ob.CommandAck):
            self.acks[msg.command] = msg.result
        elif isinstance(msg, ParamValue):
            self.params[msg.name] = msg
        self._apply_param_changes()
        return msg

    def wait(self, seconds: float, until: Callable[[], bool] | None = None) -> bool:
        """Pump for ``seconds`` or until ``until()``; True if ``until`` became true."""
        end = self.link.now() + seconds
        while (left := end - self.link.now()) > 0:
            self.pump(min(left, 0.02))
            self._check_signal()
            if until is not None and until():
                return True
        return until is not None and until()

    def _check_signal(self) -> None:
        if "signal" in self.flag:
            raise _Stop("interrupted", f"{self.flag['signal']} received")

    # --- connect -------------------------------------------------------------------------------

    def connect(self) -> None:
        if not self.wait(self.opts.connect_timeout_s, lambda: self.hb is not None):
            raise LinkTimeout(
                f"{self.url or 'the link'}: no autopilot HEARTBEAT within "
                f"{self.opts.connect_timeout_s:g} s"
            )
        assert self.hb is not None
        self.link.set_target(self.hb.system, self.hb.component)
        o = self.s.offboard
        position_msg = (
            ob.MSG_ODOMETRY if o.position_source == "odometry" else ob.MSG_LOCAL_POSITION_NED
        )
        for msg_id, hz in (
            (position_msg, o.position_rate_hz),
            (ob.MSG_ATTITUDE_QUATERNION, o.attitude_rate_hz),
            (ob.MSG_HEARTBEAT, o.heartbeat_rate_hz),
            (ob.MSG_CURRENT_MODE, o.heartbeat_rate_hz),
            (ob.MSG_EXTENDED_SYS_STATE, 5.0),
            (ob.MSG_ESTIMATOR_STATUS, 5.0),
        ):
            self.link.send_command(ob.CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)
        self.event(f"connected to system {self.hb.system}, mode {mode_name(self.hb)}")

    def read_param(self, name: str, timeout_s: float = 2.0) -> float | None:
        """A vehicle parameter by PARAM_REQUEST_READ (re-sent every 0.25 s), None if unanswered."""
        self.params.pop(name, None)
        end = self.link.now() + timeout_s
        while self.link.now() < end:
            self.link.request_param(name)
            if self.wait(min(0.25, end - self.link.now()), lambda: name in self.params):
                pv = self.params[name]
                return float(decode(pv.raw, pv.param_type))
        return None

    def hover_thrust(self) -> tuple[float, str]:
        if self.s.trim.hover_thrust is not None:
            return self.s.trim.hover_thrust, "config trim.hover_thrust"
        value = self.read_param("MPC_THR_HOVER")
        if value is None or not 0.0 < value < 1.0:
            raise VehicleStateError(
                "MPC_THR_HOVER: no usable value from the vehicle "
                f"(got {value!r}); set trim.hover_thrust in the config"
            )
        return value, "vehicle MPC_THR_HOVER"

    def inner_lag(self) -> tuple[float, str]:
        """The prediction horizon: ``offboard.lag_s``, else 1 / MC_ROLL_P of the vehicle."""
        from quadtune.core.offboard import lag_from_roll_gain

        if self.s.offboard.lag_s is not None:
            return self.s.offboard.lag_s, "config offboard.lag_s"
        roll, pitch = self.read_param("MC_ROLL_P", 1.0), self.read_param("MC_PITCH_P", 1.0)
        lag = lag_from_roll_gain(roll, pitch)
        if lag is None:
            return 0.25, "default 0.25 s (MC_ROLL_P/MC_PITCH_P unreadable)"
        return lag, f"1 / mean(MC_ROLL_P={_show(roll)}, MC_PITCH_P={_show(pitch)})"

    def simulator(self) -> tuple[bool, str]:
        """A simulator has SYS_HITL >= 1 (HITL, SIH) or SENS_EN_GPSSIM = 1 (PX4 SITL)."""
        hitl = self.read_param("SYS_HITL", 1.0)
        if hitl is not None and hitl >= 1:
            return True, f"SYS_HITL={_show(hitl)}"
        gpssim = self.read_param("SENS_EN_GPSSIM", 1.0)
        found = f"SYS_HITL={_show(hitl)}, SENS_EN_GPSSIM={_show(gpssim)}"
        return bool((gpssim or 0) >= 1), found

    # --- parameters served --------------------------------------------------------------------

    def serve_params(self, hover: float) -> None:
        from quadtune.mavlink.live_params import ranges, served_table
        from quadtune.mavlink.param_server import ParamServer, range_validator
        from quadtune.mavlink.parammap import load_param_map

        self.pmap = {e.name: e for e in load_param_map(self.opts.map_path)}
        s = replace(self.s, trim=replace(self.s.trim, hover_thrust=hover))
        self.s = s
        table = served_table(s, list(self.pmap.values()))
        assert self.hb is not None
        check = range_validator(ranges(list(self.pmap.values())))

        def validate(name: str, new: Any, old: Any) -> str | None:
            reason = check(name, new, old)
            if reason is not None:
                self.pending.append(
                    ParamChange(self.t(), name, float(old), float(new), False, reason)
                )
            return reason

        def on_change(name: str, old: Any, new: Any) -> None:
            self.pending.append(ParamChange(self.t(), name, float(old), float(new), True))

        self.server = ParamServer(
            table,
            self.hb.system,
            ob.MAV_COMP_ID_ONBOARD_COMPUTER,
            validate=validate,
            on_change=on_change,
        )
        self.rec.parameters.update({k: float(v) for k, (_t, v) in table.items()})
        self.link.serve_params(self.server)
        if self.opts.serve_url is not None:
            from quadtune.mavlink.offboard import MavutilParamLink

            self.param_link = MavutilParamLink(self.opts.serve_url, self.hb.system, self.server)

    def _apply_param_changes(self) -> None:
        from quadtune.mavlink.live_params import scenario_with

        while self.pending:
            ch = self.pending.pop(0)
            self.changes.append(ch)
            if not ch.accepted:
                self.event(f"parameter {ch.name}={ch.new:g} refused: {ch.reason}", 4)
                continue
            self.s = scenario_with(self.s, self.pmap[ch.name], ch.new)
            if self.law is not None:
                self.law.set_gains(self.s.gains)
                self.law.set_movement(self.s.movement)
                self.law.hover_thrust = self.s.trim.hover_thrust or self.law.hover_thrust
            self.event(f"parameter {ch.name}: {ch.old:g} -> {ch.new:g} (applied at once)")

    # --- sending --------------------------------------------------------------------------------

    def _send(self, cmd: OffboardCommand | None, pos_sp: Any = None) -> None:
        if self.stopped:  # nothing is streamed after a stop
            return
        if pos_sp is not None:
            self.link.send_position_target(*pos_sp)
        elif cmd is not None:
            self.link.send_attitude_target(cmd.q_ned_frd, cmd.thrust_norm)
        self.sent += 1
        self.last_send = self.link.now()

    def _yaw(self) -> float:
        if self.att is None:
            return 0.0
        return euler_from_quat_s(*self.att.q_ned_frd)[2]

    def step(self, engaged: bool) -> None:
        """Compute and send the setpoint for the latest position sample."""
        assert self.law is not None and self.pos is not None
        t_in = time.perf_counter()
        p = self.pos
        now = self.link.now()
        # the law integrates on the vehicle's clock (time_boot_ms), not on arrival times
        cmd = self.law.step(p.time_boot_ms / 1000.0, p.pos_ned_m, p.vel_ned_m_s)
        pos_sp = self._baseline_setpoint(p) if self.opts.baseline == "px4-position" else None
        self._send(cmd, pos_sp)
        self.latencies.append(time.perf_counter() - t_in)
        self.last_cmd = cmd
        self.last_pos_sp = pos_sp
        self.rec.law.append(law_row(now, p.pos_ned_m, p.vel_ned_m_s, cmd, engaged))

    def _baseline_setpoint(self, p: ob.LocalPosition) -> tuple[Any, Any, float]:
        """Stock-PX4 flying: the nearest curve point at z_ref, with v_ref along the tangent."""
        from quadtune.core.offboard import path_setpoint

        assert self.law is not None
        pc = self.law.position
        (fx, fy), (tx, ty) = path_setpoint(self.curve, pc.sigma, *p.pos_ned_m[:2])
        z_ref, v_ref = pc.field.refs_s(fx, fy)
        return (fx, fy, -z_ref), (tx * v_ref, ty * v_ref, 0.0), math.radians(pc.movement.yaw_deg)

    def resend_if_due(self) -> None:
        """Keep at least MIN_SETPOINT_RATE_HZ between position samples."""
        if self.link.now() - self.last_send >= 1.0 / MIN_SETPOINT_RATE_HZ and self.last_cmd:
            self._send(self.last_cmd, getattr(self, "last_pos_sp", None))

    def set_mode(
        self,
        main: int,
        sub: int = 0,
        stream: Callable[[ob.Incoming | None], object] | None = None,
        confirm_s: float | None = None,
        retry_refused: bool = False,
    ) -> bool:
        """DO_SET_MODE and wait for the heartbeat to show it (re-sent every 0.5 s).

        ``stream(msg)`` is called after every receive, to keep setpoints flowing meanwhile.
        False at once when PX4 acknowledges with a refusal (PX4 first ACCEPTs a mode it cannot
        enter, then sends TEMPORARILY_REJECTED), unless ``retry_refused`` (OFFBOARD, which PX4
        refuses until it has seen the setpoint stream for a while: asked again every 0.5 s), or
        after ``confirm_s`` (default ``offboard.mode_confirm_s``) without the mode.
        """
        if confirm_s is None:
            confirm_s = self.s.offboard.mode_confirm_s
        want = ob.px4_mode(main, sub)
        self.our_mode_request = want
        self.acks.pop(ob.CMD_DO_SET_MODE, None)
        self.last_mode_ack = None
        end = self.link.now() + confirm_s
        while self.link.now() < end:
            self.link.send_command(
                ob.CMD_DO_SET_MODE, ob.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub
            )
            until = self.link.now() + 0.5
            while self.link.now() < until:
                msg = self.pump(0.01)
                if stream is not None:
                    stream(msg)
                if self.hb is not None and self.hb.custom_mode == want:
                    return True
                ack = self.acks.get(ob.CMD_DO_SET_MODE)
                if ack is not None:
                    self.last_mode_ack = ack
                if ack not in (None, 0, 5):  # 0 accepted, 5 in progress
                    if not retry_refused:
                        return False
                    self.acks.pop(ob.CMD_DO_SET_MODE, None)
        return False


def mode_name(hb: ob.VehicleHeartbeat | None) -> str:
    """PX4's name of the heartbeat's mode (OFFBOARD, AUTO_LOITER, ...), as ULogs name it."""
    from quadtune.ulog.px4_msgs import NAV_STATE_NAMES

    if hb is None:
        return "unknown"
    nav = hb.nav_state
    return NAV_STATE_NAMES.get(nav, str(nav)) if nav is not None else f"mode {hb.custom_mode:#x}"


def _show(v: float | None) -> str:
    return "none" if v is None else f"{v:g}"
