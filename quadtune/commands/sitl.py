"""``quadtune sitl CONFIG``: the simulator behind MAVLink, standing in for PX4 SITL.

:func:`run_sitl` flies a :class:`~quadtune.sim.px4.vehicle.Px4Vehicle` in (scaled) real time
and serves two PX4-like UDP links (:mod:`quadtune.mavlink.sitl_link`) plus the PX4
parameters (:class:`~quadtune.mavlink.param_server.ParamServer`, component 1). It runs until
``stop`` is set (SIGINT/SIGTERM in the CLI) or ``duration_s`` of simulated time, then writes
the ULog atomically and returns a :class:`SitlResult`.

Simulated time runs at ``speed`` x wall time; MAVLink timestamps, stream rates, COM_OF_LOSS_T
and the fault times are simulated. When the machine cannot keep up, the simulation slows down
rather than skipping steps (``SitlResult.speed_achieved`` says by how much).
"""

from __future__ import annotations

import dataclasses
import math
import signal
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from quadtune.config import load_config, validate
from quadtune.core.errors import ConfigError, LogError, SimulationDiverged
from quadtune.core.params import Px4, Scenario
from quadtune.fileio import make_out_dir
from quadtune.mavlink import sitl_link as sl
from quadtune.mavlink.param_server import ListRequest, ParamServer, decode_request
from quadtune.mavlink.param_server import param_value_message as pv_message
from quadtune.mavlink.params import INT32, REAL32
from quadtune.px4 import modes as px4_modes
from quadtune.px4 import rules
from quadtune.resources import scenario_path
from quadtune.sim.px4 import commander as cm
from quadtune.sim.px4.estimator import MODELS as ESTIMATORS
from quadtune.sim.px4.position import Setpoint
from quadtune.sim.px4.vehicle import AttitudeTarget, Px4Vehicle

Address = tuple[str, int]
OnEvent = Callable[[str], None]
MAX_CATCH_UP_TICKS = 50  # ticks run back to back before the clock is allowed to slip
POSITION_STREAMS = frozenset({sl.MSG_LOCAL_POSITION_NED, sl.MSG_ODOMETRY})
#: PX4 SITL's ports for instance i: (its own off-board, off-board remote, own GCS, GCS remote,
#: SIH truth remote) = base + i.
PORT_BASES = (14580, 14540, 18570, 14550, 19410)
SETUPS = {"run-sih": rules.RUN_SIH_DEFAULT, "stock": rules.RUN_SIH_STOCK}


def instance_addresses(instance: int, host: str = "127.0.0.1") -> tuple[Address, ...]:
    """PX4 SITL's addresses for ``-i instance``, in :data:`PORT_BASES` order."""
    return tuple((host, base + instance) for base in PORT_BASES)


@dataclass(frozen=True)
class SitlOptions:
    """How ``quadtune sitl`` runs; times in simulated seconds unless named ``_wall``."""

    out_dir: Path = Path("logs/sitl")
    speed: float = 1.0
    duration_s: float | None = None
    offboard_local: Address = ("127.0.0.1", 14580)
    offboard_remote: Address = ("127.0.0.1", 14540)
    gcs_local: Address = ("127.0.0.1", 18570)
    gcs_remote: Address = ("127.0.0.1", 14550)
    takeover_at_s: float | None = None
    drop_position_s: tuple[tuple[float, float], ...] = ()
    latency_s: float = 0.0
    odometry_hz: float = 0.0
    truth_remote: Address | None = ("127.0.0.1", 19410)  # None: no ground-truth stream
    setup: str = "run-sih"  # which run-sih setup (SETUPS): what modes are available in flight
    estimator: str = "ekf2"  # the estimate's error model (sim.px4.estimator.MODELS)
    seed: int = 0
    manual_control: bool = False  # an RC is present (counts where COM_RC_IN_MODE admits RC)

    @classmethod
    def for_instance(cls, instance: int, **kw: Any) -> SitlOptions:
        """Options on PX4 SITL's ports for ``-i instance`` (``kw`` overrides any field)."""
        off_l, off_r, gcs_l, gcs_r, truth = instance_addresses(instance)
        ports = {"offboard_local": off_l, "offboard_remote": off_r, "gcs_local": gcs_l,
                 "gcs_remote": gcs_r, "truth_remote": truth}  # fmt: skip
        return cls(**{**ports, **kw})

    def check(self) -> None:
        if not 0.01 <= self.speed <= 100.0:
            raise ConfigError(f"--speed: expected 0.01..100, got {self.speed:g}")
        if self.duration_s is not None and self.duration_s <= 0:
            raise ConfigError(f"--duration: expected > 0 s, got {self.duration_s:g}")
        if not 0.0 <= self.latency_s <= 5.0:
            raise ConfigError(f"--latency-ms: expected 0..5000, got {self.latency_s * 1e3:g}")
        for t0, t1 in self.drop_position_s:
            if not 0.0 <= t0 < t1:
                raise ConfigError(f"--drop-position {t0:g}:{t1:g}: expected 0 <= T0 < T1")
        if self.odometry_hz < 0:
            raise ConfigError(f"--odometry-hz: expected >= 0, got {self.odometry_hz:g}")
        if self.setup not in SETUPS:
            raise ConfigError(f"--setup {self.setup!r}: expected one of {', '.join(SETUPS)}")
        if self.estimator not in ESTIMATORS:
            raise ConfigError(
                f"--estimator {self.estimator!r}: expected one of {', '.join(ESTIMATORS)}"
            )


@dataclass(frozen=True)
class ParamChange:
    """An accepted PARAM_SET: simulated time, name, old and new value, link."""

    t_s: float
    name: str
    old: float
    new: float
    link: str


@dataclass
class SetpointStream:
    """One run of off-board setpoints of one kind on one link, gaps under STREAM_GAP_S.

    Arrival times are when the datagram was read: simulated (``_t_s``) and wall (``_unix_s``).
    """

    link: str
    kind: str  # "attitude" or "position"
    n: int
    first_t_s: float
    last_t_s: float
    first_unix_s: float
    last_unix_s: float


@dataclass(frozen=True)
class SitlResult:
    """What ``quadtune sitl`` did (:func:`quadtune.render.sitl.sitl_json` is its ``--json``)."""

    ulog_path: Path
    stop_reason: str  # "interrupted", "duration" or "diverged"
    sim_s: float
    wall_s: float
    speed: float
    events: tuple[cm.Event, ...]
    param_changes: tuple[ParamChange, ...]
    links: dict[str, dict[str, Any]] = field(default_factory=dict)
    diverged: str | None = None
    setpoint_streams: tuple[SetpointStream, ...] = ()

    @property
    def speed_achieved(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else math.nan

    @property
    def exit_code(self) -> int:
        return SimulationDiverged.exit_code if self.diverged else 0


# --- parameters ------------------------------------------------------------------------------


def param_table(p: Px4) -> dict[str, tuple[int, float | int]]:
    """The PX4 parameters served: each field of ``sitl.px4``, INT32 for ints, REAL32 else."""
    return {
        f.name: (INT32 if isinstance(getattr(p, f.name), int) else REAL32, getattr(p, f.name))
        for f in dataclasses.fields(p)
    }


def _validator(get: Callable[[], Px4]) -> Callable[[str, float, float], str | None]:
    """PARAM_SET check: the new value must pass the config validator of ``sitl.px4``."""

    def check(name: str, new: float, old: float) -> str | None:
        raw = dataclasses.asdict(get())
        raw[name] = new
        try:
            validate(Px4, raw, "PARAM_SET sitl.px4")
        except ConfigError as exc:
            return str(exc)
        return None

    return check


# --- the running stand-in --------------------------------------------------------------------


class _Sitl:
    """The vehicle, its links and parameters, stepped one rate-loop tick at a time."""

    def __init__(self, scenario: Scenario, opts: SitlOptions, say: OnEvent) -> None:
        self.s, self.opts, self.say = scenario, opts, say
        setup = dataclasses.replace(SETUPS[opts.setup], manual_control=opts.manual_control)
        self.v = Px4Vehicle(scenario, estimator=ESTIMATORS[opts.estimator], setup=setup,
                            seed=opts.seed)  # fmt: skip
        self.sysid = scenario.sitl.px4.MAV_SYS_ID
        self.changes: list[ParamChange] = []
        self._link_name = ""
        self.server = ParamServer(
            param_table(scenario.sitl.px4),
            system=self.sysid,
            component=1,
            validate=_validator(lambda: self.v.p),
            on_change=self._param_changed,
        )
        onboard = dict(sl.ONBOARD_RATES_HZ)
        onboard[sl.MSG_ODOMETRY] = opts.odometry_hz
        self.links: list[sl.UdpEndpoint] = []
        for name, local, remote, rates in (
            ("offboard", opts.offboard_local, opts.offboard_remote, onboard),
            ("gcs", opts.gcs_local, opts.gcs_remote, sl.NORMAL_RATES_HZ),
        ):
            self.links.append(
                sl.UdpEndpoint(name, local, remote, rates, self.sysid, 1, opts.latency_s)
            )
        self.truth: sl.UdpEndpoint | None = None
        if opts.truth_remote is not None:  # SIH's own sender: send-only, from any port
            self.truth = sl.UdpEndpoint("truth", ("127.0.0.1", 0), opts.truth_remote,
                                        sl.TRUTH_RATES_HZ, self.sysid, 1)  # fmt: skip
        self.list_link: sl.UdpEndpoint | None = None
        self.took_over = False
        self.failed: set[int] = set()  # injected FAILURE_UNITs (OFF)
        self.streams: list[SetpointStream] = []
        self._told = 0

    def close(self) -> None:
        for ep in self.links:
            ep.close()
        if self.truth is not None:
            self.truth.close()

    def _param_changed(self, name: str, old: float, new: float) -> None:
        change: dict[str, Any] = {name: new}
        self.v.apply_params(dataclasses.replace(self.v.p, **change))
        self.changes.append(ParamChange(self.v.t_s, name, old, new, self._link_name))
        self.v.cmd.say(
            self.v.t_s, f"param {name}: {old:g} -> {new:g} (from {self._link_name} link)"
        )

    def telemetry(self) -> sl.Telemetry:
        v = self.v
        nav = v.cmd.nav_state
        mode = px4_modes.custom_mode_of(nav)
        m = v.estimator.m
        return sl.Telemetry(
            v.t_s, tuple(v.est_pos_ned_m), tuple(v.est_vel_ned_m_s), tuple(v.q_ned_frd),
            tuple(v.omega_frd_rad_s), v.cmd.armed, mode, px4_modes.split_custom_mode(mode)[0],
            v.landed_state, sl.FAILURE_UNIT_SENSOR_GPS not in self.failed,
            tuple(v.pos_ned_m), tuple(v.vel_ned_m_s),
            (m.horiz_accuracy_m, m.vert_accuracy_m, m.vel_accuracy_m_s),
        )  # fmt: skip

    # --- one tick ----------------------------------------------------------------------------

    def step(self) -> None:
        for ep in self.links:
            for msg in ep.receive():
                self._handle(ep, msg)
        self._faults()
        self.v.tick()
        tel = self.telemetry()
        skip = POSITION_STREAMS if self._dropping(tel.t_s) else frozenset()
        if not tel.position_valid:  # PX4 sends LOCAL_POSITION_NED only with a valid xy estimate
            skip = skip | {sl.MSG_LOCAL_POSITION_NED}
        for ep in self.links:
            ep.send_due(tel, skip)
        if self.truth is not None:
            self.truth.send_due(tel)
        if self.list_link is not None:
            for pv in self.server.due(self.v.t_s):
                self.list_link.mav.send(pv_message(pv))
        for ep in self.links:
            ep.flush()
        events = self.v.cmd.events
        while self._told < len(events):
            e = events[self._told]
            self.say(f"t={e.t_s:.3f} s: {e.text}")
            self._told += 1

    def _dropping(self, t_s: float) -> bool:
        return any(t0 <= t_s < t1 for t0, t1 in self.opts.drop_position_s)

    def _faults(self) -> None:
        t = self.v.t_s
        if (
            self.opts.takeover_at_s is not None
            and not self.took_over
            and t >= self.opts.takeover_at_s
        ):
            self.took_over = True
            self.v.cmd.enter(t, cm.NAV_POSCTL, "RC switch (pilot takeover)")  # a pilot

    def _handle(self, ep: sl.UdpEndpoint, msg: Any) -> None:
        self._link_name = ep.name
        forward, mine = sl.routing(msg, self.sysid, 1)
        if forward:  # PX4 SITL starts both links with forwarding (-f)
            for other in self.links:
                if other is not ep:
                    other.forward(bytes(msg.get_msgbuf()))
        if not mine:
            return
        req = decode_request(msg)
        if req is not None:
            for pv in self.server.handle(req, self.v.t_s):
                ep.mav.send(pv_message(pv))
            if isinstance(req, ListRequest) and self.server.listing:
                self.list_link = ep
            return
        rec = sl.decode(msg)
        if isinstance(rec, sl.Command):
            self._command(ep, rec)
            return
        if sl.FAILURE_UNIT_SYSTEM_MAVLINK_SIGNAL in self.failed:
            return  # the uplink is down: setpoints never reach the vehicle
        if msg.get_type() == "MANUAL_CONTROL" and msg.target in (0, self.sysid):
            self.v.cmd.note_manual_control(self.v.t_s)
            return
        if isinstance(rec, sl.AttitudeTargetMsg) and rec.target_system in (0, self.sysid):
            self._note_setpoint(ep.name, "attitude")
            self._attitude_target(rec)
        elif (
            isinstance(rec, sl.PositionTargetMsg)
            and rec.target_system in (0, self.sysid)
            and rec.frame == sl.MAV_FRAME_LOCAL_NED
        ):
            self._note_setpoint(ep.name, "position")
            sp = Setpoint(np.array(rec.pos_ned_m), np.array(rec.vel_ned_m_s),
                          np.array(rec.acc_ned_m_s2), rec.yaw_rad, rec.yaw_rate_rad_s)  # fmt: skip
            self.v.set_position_target(sp)

    def _note_setpoint(self, link: str, kind: str) -> None:
        """Record the arrival of one setpoint (simulated and wall time)."""
        t, unix = self.v.t_s, time.time()
        for st in reversed(self.streams):
            if (st.link, st.kind) == (link, kind):
                if t - st.last_t_s <= cm.STREAM_GAP_S:
                    st.n, st.last_t_s, st.last_unix_s = st.n + 1, t, unix
                    return
                break
        self.streams.append(SetpointStream(link, kind, 1, t, t, unix, unix))

    def _inject_failure(self, unit: int, kind: int, src: str) -> int:
        """MAV_CMD_INJECT_FAILURE: GPS (the position estimate) or the MAVLink uplink, OFF/OK."""
        known = (sl.FAILURE_UNIT_SENSOR_GPS, sl.FAILURE_UNIT_SYSTEM_MAVLINK_SIGNAL)
        if unit not in known or kind not in (sl.FAILURE_TYPE_OK, sl.FAILURE_TYPE_OFF):
            return sl.RESULT_UNSUPPORTED
        what = {sl.FAILURE_UNIT_SENSOR_GPS: "position estimate",
                sl.FAILURE_UNIT_SYSTEM_MAVLINK_SIGNAL: "setpoint uplink"}[unit]  # fmt: skip
        if kind == sl.FAILURE_TYPE_OFF:
            self.failed.add(unit)
            self.v.cmd.say(self.v.t_s, f"failure injected: {what} off (from {src})", 4)
        else:
            self.failed.discard(unit)
            self.v.cmd.say(self.v.t_s, f"failure cleared: {what} ok (from {src})")
        return sl.RESULT_ACCEPTED

    def _attitude_target(self, rec: sl.AttitudeTargetMsg) -> None:
        q = rec.q
        if q is not None:
            n = math.sqrt(sum(c * c for c in q))
            if not math.isfinite(n) or n < 1e-6:
                return  # PX4 drops a setpoint without a usable quaternion
            q = (q[0] / n, q[1] / n, q[2] / n, q[3] / n)
        self.v.set_attitude_target(AttitudeTarget(q, rec.body_rates_rad_s, rec.thrust))

    def _command(self, ep: sl.UdpEndpoint, c: sl.Command) -> None:
        if c.target_system not in (0, self.sysid) or c.target_component not in (0, 1):
            return
        result = self._run_command(ep, c)
        if c.ack and c.command == sl.CMD_DO_SET_MODE:
            # PX4 acks DO_SET_MODE twice: ACCEPTED at once, then the outcome of the switch
            ep.mav.command_ack_send(c.command, sl.RESULT_ACCEPTED, 0, 0, c.system, c.component)
        ep.mav.command_ack_send(c.command, result, 0, 0, c.system, c.component)  # SET_MODE too

    def _run_command(self, ep: sl.UdpEndpoint, c: sl.Command) -> int:
        v, t, p = self.v, self.v.t_s, c.params
        src = f"{ep.name} link"
        if c.command == sl.CMD_COMPONENT_ARM_DISARM:
            return v.cmd.arm(t, p[0] >= 0.5, p[1] == sl.ARM_FORCE_MAGIC, src)
        if c.command == sl.CMD_DO_SET_MODE:
            nav = px4_modes.nav_state_of(int(p[1]), int(p[2]))
            if nav is None or not int(p[0]) & sl.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                v.cmd.say(t, f"mode {int(p[1])}/{int(p[2])} not supported (from {src})", 4)
                return sl.RESULT_UNSUPPORTED
            if nav == cm.NAV_AUTO_TAKEOFF:
                return v.takeoff(None, src)
            return v.cmd.set_mode(t, nav, src)
        if c.command == sl.CMD_NAV_TAKEOFF:
            return v.takeoff(p[6] if math.isfinite(p[6]) and p[6] > 0 else None, src)
        if c.command == sl.CMD_NAV_LAND:
            return v.cmd.set_mode(t, cm.NAV_AUTO_LAND, src)
        if c.command == sl.CMD_SET_MESSAGE_INTERVAL:
            return ep.set_interval(int(p[0]), p[1], t)
        if c.command == sl.CMD_INJECT_FAILURE:
            return self._inject_failure(int(p[0]), int(p[1]), src)
        if c.command == sl.CMD_REQUEST_MESSAGE:
            return (
                sl.RESULT_ACCEPTED
                if ep.send_now(int(p[0]), self.telemetry())
                else sl.RESULT_UNSUPPORTED
            )
        return sl.RESULT_UNSUPPORTED

    def diverged(self) -> str | None:
        x = self.v.x
        if not np.all(np.isfinite(x)):
            return f"at t = {self.v.t_s:.3f} s: non-finite state"
        bound = self.s.simulation.bound_m
        if float(np.max(np.abs(x[0:3]))) > bound:
            return f"at t = {self.v.t_s:.3f} s: left the {bound:g} m box"
        return None


# --- the command -----------------------------------------------------------------------------


def ulog_path_for(out_dir: Path, config: Path) -> Path:
    """``DIR/sitl-<config stem>-<UTC time>.ulg``."""
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%S")
    return out_dir / f"sitl-{config.stem}-{stamp}.ulg"


def _run_loop(sim: _Sitl, opts: SitlOptions, stop: threading.Event) -> tuple[str, str | None]:
    """Step in scaled real time until stopped; (stop reason, divergence or None)."""
    dt = sim.v.dt_s
    wall0 = time.monotonic()
    while True:
        if stop.is_set():
            return "interrupted", None
        target = (time.monotonic() - wall0) * opts.speed
        ticks = 0
        while sim.v.t_s + dt <= target and ticks < MAX_CATCH_UP_TICKS:
            sim.step()
            ticks += 1
            if (why := sim.diverged()) is not None:
                return "diverged", why
            if opts.duration_s is not None and sim.v.t_s >= opts.duration_s - 1e-9:
                return "duration", None
        if ticks == MAX_CATCH_UP_TICKS:  # behind: let the clock slip instead of racing
            wall0 = time.monotonic() - sim.v.t_s / opts.speed
        wait = (sim.v.t_s + dt) / opts.speed - (time.monotonic() - wall0)
        sl.wait_readable(sim.links, min(wait, 0.05))


def run_sitl(
    config: Path,
    overrides: Sequence[str] = (),
    opts: SitlOptions = SitlOptions(),
    stop: threading.Event | None = None,
    on_event: OnEvent | None = None,
) -> SitlResult:
    """Run the stand-in until ``stop`` or ``opts.duration_s``; write its ULog; the result."""
    say = on_event or (lambda _m: None)
    opts.check()
    config = scenario_path(Path(config))
    scenario = load_config(config, overrides)
    make_out_dir(opts.out_dir, "--out", ConfigError)
    path = ulog_path_for(opts.out_dir, config)
    stop = stop or threading.Event()
    sim = _Sitl(scenario, opts, say)
    params0 = {k: v for k, (_t, v) in param_table(scenario.sitl.px4).items()}
    off, gcs = sim.links
    say(
        f"ready: offboard link {off.local[0]}:{off.local[1]} -> {off.remote[0]}:{off.remote[1]}, "
        f"gcs link {gcs.local[0]}:{gcs.local[1]} -> {gcs.remote[0]}:{gcs.remote[1]}, "
        f"speed {opts.speed:g}x"
    )
    wall0 = time.monotonic()
    reason, why = "interrupted", None
    try:
        reason, why = _run_loop(sim, opts, stop)
    except KeyboardInterrupt:
        reason = "interrupted"
    finally:
        wall = time.monotonic() - wall0
        sim.close()
        events = tuple(sim.v.cmd.events)
        messages = [(e.t_s, e.level, e.text) for e in events]
        if why is not None:
            messages.append((sim.v.t_s, 3, f"simulation stopped {why}"))
        for st in sim.streams:
            text = f"setpoint stream: {st.n} {st.kind} from the {st.link} link"
            messages.append((st.last_t_s, 6, f"{text}, {st.first_t_s:.3f}..{st.last_t_s:.3f} s"))
        messages.sort(key=lambda m: m[0])
        from quadtune.ulog.sitl_log import write_sitl_ulog

        try:
            m = sim.v.estimator.m
            accuracy = (m.horiz_accuracy_m, m.vert_accuracy_m, m.vel_accuracy_m_s)
            write_sitl_ulog(path, scenario, sim.v.record.columns(), params0, messages, accuracy)
        except OSError as exc:  # the directory was checked at the start; the disk may be full
            raise LogError(f"{path}: cannot write the ULog ({exc.strerror or exc})") from None
    links = {ep.name: {"local": list(ep.local), "remote": list(ep.remote), "sent": ep.sent,
                       "received": ep.received} for ep in sim.links}  # fmt: skip
    return SitlResult(path, reason, sim.v.t_s, wall, opts.speed, events, tuple(sim.changes),
                      links, why, tuple(sim.streams))  # fmt: skip


def run_sitl_until_signal(
    config: Path,
    overrides: Sequence[str] = (),
    opts: SitlOptions = SitlOptions(),
    on_event: OnEvent | None = None,
) -> SitlResult:
    """:func:`run_sitl` until SIGINT or SIGTERM (or ``opts.duration_s``): the signals stop
    the run, which then writes its ULog; their handlers are restored after."""
    stop = threading.Event()
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, lambda *_: stop.set())
    try:
        return run_sitl(config, overrides, opts, stop, on_event)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def parse_window_list(items: Sequence[str], option: str) -> tuple[tuple[float, float], ...]:
    """``T0:T1`` strings (simulated seconds) to pairs; ConfigError naming ``option``."""
    out = []
    for item in items:
        a, sep, b = item.partition(":")
        try:
            if not sep:
                raise ValueError
            out.append((float(a), float(b)))
        except ValueError:
            raise ConfigError(f"{option} {item!r}: expected T0:T1 in seconds") from None
    return tuple(out)


def instance_ports(
    instance: int,
    *,
    offboard_port: int | None = None,
    gcs_port: int | None = None,
    truth_port: int | None = None,
    offboard_local: str | None = None,
    offboard_remote: str | None = None,
    gcs_local: str | None = None,
    gcs_remote: str | None = None,
) -> dict[str, Address]:
    """The link addresses of ``-i instance`` as PX4 SITL has them, with the CLI's overrides:
    ``*_port`` replaces a remote port (as run-sih's options do), ``HOST:PORT`` strings a whole
    address. SitlOptions field -> address."""
    off_l, off_r, gcs_l, gcs_r, truth = instance_addresses(instance)
    for port, option in ((offboard_port, "--offboard-port"), (gcs_port, "--gcs-port"),
                         (truth_port, "--truth-port")):  # fmt: skip
        if port is not None and not 1 <= port <= 65535:
            raise ConfigError(f"{option} {port}: expected a port 1..65535")
    out = {
        "offboard_local": off_l,
        "offboard_remote": (off_r[0], offboard_port) if offboard_port else off_r,
        "gcs_local": gcs_l,
        "gcs_remote": (gcs_r[0], gcs_port) if gcs_port else gcs_r,
        "truth_remote": (truth[0], truth_port) if truth_port else truth,
    }
    for key, text, option in (
        ("offboard_local", offboard_local, "--offboard-local"),
        ("offboard_remote", offboard_remote, "--offboard-remote"),
        ("gcs_local", gcs_local, "--gcs-local"),
        ("gcs_remote", gcs_remote, "--gcs-remote"),
    ):
        if text is not None:
            out[key] = parse_address(text, option)
    return out


def parse_address(text: str, option: str) -> Address:
    """``HOST:PORT`` (or just ``PORT``, on 127.0.0.1) to an address; ConfigError otherwise."""
    host, sep, port = text.rpartition(":")
    try:
        n = int(port)
        if not 0 <= n <= 65535:
            raise ValueError
    except ValueError:
        raise ConfigError(f"{option} {text!r}: expected HOST:PORT with a port 0..65535") from None
    return (host if sep and host else "127.0.0.1", n)


__all__ = ["SitlOptions", "SitlResult", "ParamChange", "run_sitl", "run_sitl_until_signal",
           "param_table", "instance_addresses"]  # fmt: skip
