"""The MAVLink side of ``quadtune sitl``: UDP links that behave like PX4 SITL's, and its messages.

Each :class:`UdpEndpoint` is one PX4 MAVLink instance: a UDP socket bound to its own local
port, sending to a remote address (PX4 SITL: 14580 -> 14540 off-board, 18570 -> 14550 ground
station). Like PX4, it locks onto the address of the first datagram it receives and answers
there from then on. Streams run at per-link rates in simulated time, changed with
MAV_CMD_SET_MESSAGE_INTERVAL on the link the command came on (HEARTBEAT included).
``latency_s`` holds every datagram, in and out, for that long (wall time) before it is
delivered.

Incoming messages are decoded into the frozen records below; outgoing ones are encoded from
a :class:`Telemetry` snapshot. Nothing here knows about the simulator.
"""

from __future__ import annotations

import contextlib
import math
import select
import socket
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from quadtune.core import frames
from quadtune.core.errors import LinkError

MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4 = 2, 12
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAV_MODE_FLAG_GUIDED_ENABLED = 1, 8
MAV_MODE_FLAG_STABILIZE_ENABLED, MAV_MODE_FLAG_AUTO_ENABLED = 16, 4
MAV_MODE_FLAG_MANUAL_INPUT_ENABLED, MAV_MODE_FLAG_SAFETY_ARMED = 64, 128
MAV_STATE_STANDBY, MAV_STATE_ACTIVE = 3, 4
MAV_FRAME_LOCAL_NED, MAV_FRAME_BODY_FRD = 1, 12

MSG_HEARTBEAT, MSG_SYS_STATUS, MSG_ATTITUDE_QUATERNION, MSG_LOCAL_POSITION_NED = 0, 1, 31, 32
MSG_ESTIMATOR_STATUS, MSG_EXTENDED_SYS_STATE, MSG_ODOMETRY = 230, 245, 331
MSG_HIL_STATE_QUATERNION = 115
#: SIH's ground truth: HIL_STATE_QUATERNION at 25 Hz to 127.0.0.1:(19410 + instance).
TRUTH_RATES_HZ = {MSG_HIL_STATE_QUATERNION: 25.0}
#: SIH's home (SIH_LOC_LAT0, SIH_LOC_LON0 in degrees, SIH_LOC_H0 in m), the truth's origin.
SIH_HOME = (47.397742, 8.545594, 489.4)
STREAMS = (
    MSG_HEARTBEAT,
    MSG_SYS_STATUS,
    MSG_ATTITUDE_QUATERNION,
    MSG_LOCAL_POSITION_NED,
    MSG_ESTIMATOR_STATUS,
    MSG_EXTENDED_SYS_STATE,
    MSG_ODOMETRY,
    MSG_HIL_STATE_QUATERNION,
)
#: PX4's "onboard" mode defaults (Hz) for the off-board link, and "normal" for the GCS link.
ONBOARD_RATES_HZ = {0: 1.0, 1: 5.0, 31: 50.0, 32: 30.0, 230: 5.0, 245: 5.0, 331: 0.0}
NORMAL_RATES_HZ = {0: 1.0, 1: 1.0, 31: 10.0, 32: 1.0, 230: 1.0, 245: 1.0, 331: 0.0}
#: ESTIMATOR_STATUS flags of a healthy local estimate without GPS (attitude, velocities,
#: relative horizontal position, vertical position, predicted horizontal position).
ESTIMATOR_OK_FLAGS = 1 | 2 | 4 | 8 | 32 | 256
#: ... and of one that has lost its position (attitude only), as after a failed position source.
ESTIMATOR_ATTITUDE_ONLY = 1
ODOMETRY_GOOD, ODOMETRY_FAILED = 100, -1  # ODOMETRY.quality: percent, -1 = failed

CMD_NAV_LAND, CMD_NAV_TAKEOFF, CMD_DO_SET_MODE = 21, 22, 176
CMD_COMPONENT_ARM_DISARM, CMD_SET_MESSAGE_INTERVAL, CMD_REQUEST_MESSAGE = 400, 511, 512
CMD_INJECT_FAILURE = 420
#: MAV_CMD_INJECT_FAILURE units and types the stand-in knows (FAILURE_UNIT, FAILURE_TYPE).
FAILURE_UNIT_SENSOR_GPS, FAILURE_UNIT_SYSTEM_MAVLINK_SIGNAL = 4, 105
FAILURE_TYPE_OK, FAILURE_TYPE_OFF = 0, 1
ARM_FORCE_MAGIC = 21196.0
RESULT_ACCEPTED, RESULT_TEMPORARILY_REJECTED, RESULT_DENIED = 0, 1, 2
RESULT_UNSUPPORTED, RESULT_FAILED = 3, 4

ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE = 1, 2, 4
ATT_IGNORE_THRUST, ATT_IGNORE_ATTITUDE = 64, 128
POS_IGNORE_POS, POS_IGNORE_VEL, POS_IGNORE_ACC = (1, 2, 4), (8, 16, 32), (64, 128, 256)
POS_IGNORE_YAW, POS_IGNORE_YAW_RATE = 1024, 2048

Address = tuple[str, int]


# --- decoded incoming messages ---------------------------------------------------------------


@dataclass(frozen=True)
class Command:
    """A COMMAND_LONG from (``system``, ``component``), or a SET_MODE as DO_SET_MODE."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    system: int
    component: int
    target_system: int
    target_component: int
    ack: bool = True  # False for SET_MODE: PX4 acks it once, a DO_SET_MODE twice


@dataclass(frozen=True)
class AttitudeTargetMsg:
    """SET_ATTITUDE_TARGET: None where the type mask says "ignore"."""

    target_system: int
    q: tuple[float, float, float, float] | None
    body_rates_rad_s: tuple[float | None, float | None, float | None]
    thrust: float | None


@dataclass(frozen=True)
class PositionTargetMsg:
    """SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED; NaN where ignored (PX4 meaning)."""

    target_system: int
    frame: int
    pos_ned_m: tuple[float, float, float]
    vel_ned_m_s: tuple[float, float, float]
    acc_ned_m_s2: tuple[float, float, float]
    yaw_rad: float
    yaw_rate_rad_s: float


Incoming = Command | AttitudeTargetMsg | PositionTargetMsg


def _masked(values: Sequence[float], mask: int, bits: Sequence[int]) -> tuple[float, ...]:
    return tuple(math.nan if mask & b else float(v) for v, b in zip(values, bits, strict=True))


def decode(msg: Any) -> Incoming | None:
    """The record of a pymavlink message this stand-in acts on, else None."""
    kind = msg.get_type()
    src = (msg.get_srcSystem(), msg.get_srcComponent())
    if kind == "COMMAND_LONG":
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        return Command(msg.command, p, *src, msg.target_system, msg.target_component)
    if kind == "SET_MODE":
        p = (float(msg.base_mode), float((msg.custom_mode >> 16) & 0xFF),
             float((msg.custom_mode >> 24) & 0xFF), 0.0, 0.0, 0.0, 0.0)  # fmt: skip
        return Command(CMD_DO_SET_MODE, p, *src, msg.target_system, 0, ack=False)
    if kind == "SET_ATTITUDE_TARGET":
        m = msg.type_mask
        rates = (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate)
        bits = (ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE)
        return AttitudeTargetMsg(
            msg.target_system,
            None if m & ATT_IGNORE_ATTITUDE else tuple(float(v) for v in msg.q),  # type: ignore[arg-type]
            tuple(None if m & b else float(r) for r, b in zip(rates, bits, strict=True)),  # type: ignore[arg-type]
            None if m & ATT_IGNORE_THRUST else float(msg.thrust),
        )
    if kind == "SET_POSITION_TARGET_LOCAL_NED":
        m = msg.type_mask
        return PositionTargetMsg(
            msg.target_system,
            msg.coordinate_frame,
            _masked((msg.x, msg.y, msg.z), m, POS_IGNORE_POS),  # type: ignore[arg-type]
            _masked((msg.vx, msg.vy, msg.vz), m, POS_IGNORE_VEL),  # type: ignore[arg-type]
            _masked((msg.afx, msg.afy, msg.afz), m, POS_IGNORE_ACC),  # type: ignore[arg-type]
            math.nan if m & POS_IGNORE_YAW else float(msg.yaw),
            math.nan if m & POS_IGNORE_YAW_RATE else float(msg.yaw_rate),
        )
    return None


def routing(msg: Any, system: int, component: int) -> tuple[bool, bool]:
    """(forward to the other links, handle here) for a received message, as PX4 routes.

    Broadcasts and messages for other systems or components are forwarded; those for
    (``system``, ``component``) only handled; a target component of 0 is both.
    """
    target_sys = getattr(msg, "target_system", None)
    if target_sys is None:
        return True, True
    target_comp = getattr(msg, "target_component", 0)
    if target_sys == 0:
        return True, True
    if target_sys != system:
        return True, False
    if target_comp == 0:
        return True, True
    return target_comp != component, target_comp == component


# --- outgoing telemetry ----------------------------------------------------------------------


@dataclass(frozen=True)
class Telemetry:
    """What the vehicle reports, at simulated time ``t_s`` (NED/FRD, SI)."""

    t_s: float
    pos_ned_m: tuple[float, float, float]
    vel_ned_m_s: tuple[float, float, float]
    q_ned_frd: tuple[float, float, float, float]
    omega_frd_rad_s: tuple[float, float, float]
    armed: bool
    custom_mode: int
    main_mode: int
    landed_state: int
    position_valid: bool = True
    truth_pos_ned_m: tuple[float, float, float] | None = None  # None: the estimate is the truth
    truth_vel_ned_m_s: tuple[float, float, float] | None = None
    accuracy_m: tuple[float, float, float] = (0.1, 0.1, 0.1)  # horiz, vert position; velocity

    @property
    def time_boot_ms(self) -> int:
        return int(self.t_s * 1000.0) & 0xFFFFFFFF

    @property
    def time_usec(self) -> int:
        return int(self.t_s * 1e6)

    @property
    def base_mode(self) -> int:
        """PX4's base_mode flags for the mode (custom mode enabled, armed, mode class)."""
        flags = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MAV_MODE_FLAG_STABILIZE_ENABLED
        if self.armed:
            flags |= MAV_MODE_FLAG_SAFETY_ARMED
        if self.main_mode in (4, 6):  # AUTO, OFFBOARD
            flags |= MAV_MODE_FLAG_AUTO_ENABLED | MAV_MODE_FLAG_GUIDED_ENABLED
        else:
            flags |= MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        return flags


def _send_stream(mav: Any, msgid: int, tel: Telemetry) -> bool:
    """Send message ``msgid`` from ``tel``; False if it is not one this link can send."""
    x, y, z = tel.pos_ned_m
    vx, vy, vz = tel.vel_ned_m_s
    w, qx, qy, qz = tel.q_ned_frd
    p, q, r = tel.omega_frd_rad_s
    if msgid == MSG_HEARTBEAT:
        status = MAV_STATE_ACTIVE if tel.armed else MAV_STATE_STANDBY
        mav.heartbeat_send(MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, tel.base_mode, tel.custom_mode,
                           status)  # fmt: skip
    elif msgid == MSG_LOCAL_POSITION_NED:
        mav.local_position_ned_send(tel.time_boot_ms, x, y, z, vx, vy, vz)
    elif msgid == MSG_ATTITUDE_QUATERNION:
        mav.attitude_quaternion_send(tel.time_boot_ms, w, qx, qy, qz, p, q, r)
    elif msgid == MSG_EXTENDED_SYS_STATE:
        mav.extended_sys_state_send(0, tel.landed_state)
    elif msgid == MSG_SYS_STATUS:
        sensors = 0x0020_FC2F  # gyro, accel, mag, baro, attitude, position, motors, AHRS...
        mav.sys_status_send(sensors, sensors, sensors, 200, 16200, -1, 100, 0, 0, 0, 0, 0, 0)
    elif msgid == MSG_ESTIMATOR_STATUS:
        flags = ESTIMATOR_OK_FLAGS if tel.position_valid else ESTIMATOR_ATTITUDE_ONLY
        eph, epv, _ev = tel.accuracy_m
        mav.estimator_status_send(tel.time_usec, flags, 0.1, 0.1, 0.1, 0.1, 0.0, 0.0, eph, epv)
    elif msgid == MSG_HIL_STATE_QUATERNION:
        _send_truth(mav, tel)
    elif msgid == MSG_ODOMETRY:
        vb = frames.frd_from_ned_s(tel.q_ned_frd, tel.vel_ned_m_s)
        nan21 = [math.nan] * 21
        quality = ODOMETRY_GOOD if tel.position_valid else ODOMETRY_FAILED
        mav.odometry_send(tel.time_usec, MAV_FRAME_LOCAL_NED, MAV_FRAME_BODY_FRD, x, y, z,
                          [w, qx, qy, qz], vb[0], vb[1], vb[2], p, q, r, nan21, nan21,
                          quality=quality)  # fmt: skip
    else:
        return False
    return True


def _send_truth(mav: Any, tel: Telemetry) -> None:
    """HIL_STATE_QUATERNION of the true state, as SIH sends it (lat/lon 1e-7 deg, alt mm, cm/s)."""
    n, e, d = tel.truth_pos_ned_m or tel.pos_ned_m
    vn, ve, vd = tel.truth_vel_ned_m_s or tel.vel_ned_m_s
    lat0, lon0, h0 = SIH_HOME
    lat, lon = frames.latlon_from_ne_s(lat0, lon0, n, e)
    p, q, r = tel.omega_frd_rad_s
    mav.hil_state_quaternion_send(
        tel.time_usec, list(tel.q_ned_frd), p, q, r, round(lat * 1e7), round(lon * 1e7),
        round((h0 - d) * 1e3), round(vn * 100), round(ve * 100), round(vd * 100), 0, 0, 0, 0, 0,
    )  # fmt: skip


# --- one UDP link ----------------------------------------------------------------------------


class UdpEndpoint:
    """One PX4-like MAVLink instance on UDP (see the module docstring).

    ``clock`` is wall time (for latency); stream scheduling takes simulated times.
    """

    def __init__(
        self,
        name: str,
        local: Address,
        remote: Address,
        rates_hz: dict[int, float],
        system: int = 1,
        component: int = 1,
        latency_s: float = 0.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        from pymavlink.dialects.v20 import common

        self.name, self.remote, self.latency_s, self.clock = name, remote, latency_s, clock
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind(local)
        except OSError as exc:
            self.sock.close()
            raise LinkError(
                f"{name} link: cannot bind UDP {local[0]}:{local[1]} ({exc.strerror})"
            ) from None
        self.sock.setblocking(False)
        self.local: Address = self.sock.getsockname()
        self.locked = False
        self.mav = common.MAVLink(self, srcSystem=system, srcComponent=component)
        self.mav.robust_parsing = True
        self.default_rates_hz = dict(rates_hz)
        self.interval_s: dict[int, float] = {}
        self.next_due_s: dict[int, float] = {}
        for msgid in STREAMS:
            self.set_rate(msgid, rates_hz.get(msgid, 0.0), 0.0)
        self._out: deque[tuple[float, bytes]] = deque()
        self._in: deque[tuple[float, bytes]] = deque()
        self.sent = 0
        self.received = 0

    # pymavlink writes encoded frames here
    def write(self, buf: bytes) -> None:
        if self.latency_s > 0.0:
            self._out.append((self.clock() + self.latency_s, bytes(buf)))
        else:
            self._sendto(bytes(buf))

    def forward(self, frame: bytes) -> None:
        """Send a frame received on another link, unchanged (latency applies)."""
        self.write(frame)

    def _sendto(self, buf: bytes) -> None:
        try:
            self.sock.sendto(buf, self.remote)
            self.sent += 1
        except OSError:
            pass  # nobody listening (ICMP refused) is normal for UDP: PX4 keeps sending too

    def fileno(self) -> int:
        return self.sock.fileno()

    def set_rate(self, msgid: int, rate_hz: float, now_s: float) -> None:
        self.interval_s[msgid] = 1.0 / rate_hz if rate_hz > 0 else math.inf
        self.next_due_s[msgid] = now_s

    def set_interval(self, msgid: int, interval_us: float, now_s: float) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL: -1 off, 0 default, else microseconds. A MAV_RESULT."""
        if msgid not in STREAMS:
            return RESULT_UNSUPPORTED
        if interval_us < 0:
            self.set_rate(msgid, 0.0, now_s)
        elif interval_us == 0:
            self.set_rate(msgid, self.default_rates_hz.get(msgid, 0.0), now_s)
        else:
            self.set_rate(msgid, 1e6 / interval_us, now_s)
        return RESULT_ACCEPTED

    def send_due(self, tel: Telemetry, skip: frozenset[int] = frozenset()) -> None:
        """Send every stream whose time has come at ``tel.t_s`` (``skip``: suppressed now)."""
        for msgid, interval in self.interval_s.items():
            if math.isinf(interval) or tel.t_s < self.next_due_s[msgid]:
                continue
            nxt = self.next_due_s[msgid] + interval
            self.next_due_s[msgid] = nxt if nxt > tel.t_s else tel.t_s + interval
            if msgid not in skip:
                _send_stream(self.mav, msgid, tel)

    def send_now(self, msgid: int, tel: Telemetry) -> bool:
        return _send_stream(self.mav, msgid, tel)

    def receive(self) -> list[Any]:
        """Every message that has arrived (and served its latency); locks onto the first peer."""
        now = self.clock()
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break  # ICMP port unreachable from an earlier send: ignore, as PX4 does
            if not self.locked:
                self.remote, self.locked = addr, True
            self._in.append((now + self.latency_s, data))
        out: list[Any] = []
        while self._in and self._in[0][0] <= now:
            msgs = self.mav.parse_buffer(self._in.popleft()[1]) or []
            out.extend(m for m in msgs if m.get_type() != "BAD_DATA")
        self.received += len(out)
        return out

    def flush(self) -> None:
        """Send the outgoing datagrams whose latency has passed."""
        now = self.clock()
        while self._out and self._out[0][0] <= now:
            self._sendto(self._out.popleft()[1])

    def close(self) -> None:
        self.sock.close()


def wait_readable(endpoints: Sequence[UdpEndpoint], timeout_s: float) -> None:
    """Block until a datagram arrives on any endpoint, or ``timeout_s`` passes."""
    if timeout_s <= 0:
        return
    with contextlib.suppress(InterruptedError, ValueError):
        select.select(endpoints, [], [], timeout_s)
