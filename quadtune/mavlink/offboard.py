"""The off-board link: the MAVLink messages ``fly`` reads and sends, and a pymavlink transport.

:class:`OffboardLink` is the interface the adapter uses; :class:`MavutilOffboardLink` speaks
real MAVLink 2, and the tests' ``helpers/fake_px4.py`` is an in-memory PX4 with a virtual
clock for unit tests. Incoming messages are decoded into the small frozen records below (NED,
FRD, SI); everything else is dropped, except parameter requests for our own component, which
go to the attached parameter server.

We are a companion computer: system id = the vehicle's, component 191
(MAV_COMP_ID_ONBOARD_COMPUTER), type MAV_TYPE_ONBOARD_CONTROLLER.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import time
from dataclasses import dataclass
from typing import Any, Protocol

from quadtune.core.errors import LinkError
from quadtune.mavlink.link import ParamValue, _raw_param_value
from quadtune.px4 import modes as pm

MAV_COMP_ID_ONBOARD_COMPUTER = 191
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1

# MAV_CMD ids
CMD_NAV_LAND = 21
CMD_DO_SET_MODE = 176
CMD_COMPONENT_ARM_DISARM = 400
CMD_SET_MESSAGE_INTERVAL = 511
MAV_RESULT_ACCEPTED = 0

# message ids whose rates fly requests
MSG_HEARTBEAT = 0
MSG_ATTITUDE_QUATERNION = 31
MSG_LOCAL_POSITION_NED = 32
MSG_ESTIMATOR_STATUS = 230
MSG_EXTENDED_SYS_STATE = 245
MSG_ODOMETRY = 331
MSG_CURRENT_MODE = 436  # PX4 sends it when vehicle_status changes; its HEARTBEAT is fixed at 1 Hz
MAV_FRAME_BODY_FRD = 12

# PX4 custom modes (quadtune.px4.modes): (main << 16) | (sub << 24)
PX4_MAIN_POSCTL = pm.MAIN_POSCTL
PX4_MAIN_AUTO = pm.MAIN_AUTO
PX4_MAIN_OFFBOARD = pm.MAIN_OFFBOARD
PX4_SUB_LOITER = pm.SUB_LOITER
PX4_SUB_LAND = pm.SUB_LAND

LANDED_ON_GROUND = 1
LANDED_IN_AIR = 2

# ESTIMATOR_STATUS flags: what a usable local estimate needs, and what spoils it
ESTIMATOR_NEEDED = 1 | 2 | 4 | 8 | 32  # attitude, v_xy, v_z, pos_xy (rel), pos_z
ESTIMATOR_BAD = 128 | 1024 | 2048  # constant-position mode, GPS glitch, accel error

ATT_TYPEMASK_IGNORE_RATES = 1 | 2 | 4
POS_TYPEMASK_POSITION_YAW = 8 | 16 | 32 | 64 | 128 | 256 | 2048
POS_TYPEMASK_POS_VEL_YAW = 64 | 128 | 256 | 2048
MAV_FRAME_LOCAL_NED = 1


px4_mode = pm.custom_mode


@dataclass(frozen=True)
class VehicleHeartbeat:
    """The autopilot's HEARTBEAT."""

    system: int
    component: int
    base_mode: int
    custom_mode: int
    system_status: int

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def main_mode(self) -> int:
        return (self.custom_mode >> 16) & 0xFF

    @property
    def nav_state(self) -> int | None:
        """PX4's vehicle_status.nav_state for the custom mode (None if unknown)."""
        return pm.nav_state_of(*pm.split_custom_mode(self.custom_mode))


@dataclass(frozen=True)
class LocalPosition:
    """Position (m) and velocity (m/s) in PX4's local NED frame, from LOCAL_POSITION_NED or
    ODOMETRY (``source``); ``valid`` is False when ODOMETRY's quality says it failed (-1)."""

    time_boot_ms: int
    pos_ned_m: tuple[float, float, float]
    vel_ned_m_s: tuple[float, float, float]
    source: str = "local_position_ned"
    valid: bool = True

    @property
    def finite(self) -> bool:
        return all(math.isfinite(v) for v in self.pos_ned_m + self.vel_ned_m_s)


def odometry_position(
    time_usec: int,
    frame_id: int,
    child_frame_id: int,
    pos_ned_m: tuple[float, float, float],
    q_ned_frd: tuple[float, float, float, float],
    vel_m_s: tuple[float, float, float],
    quality: int,
) -> LocalPosition | None:
    """An ODOMETRY in the local NED frame as a :class:`LocalPosition` (None in other frames).

    PX4 sends the velocity in the body frame (child_frame_id BODY_FRD): it is rotated to NED
    with the message's own attitude quaternion.
    """
    if frame_id != MAV_FRAME_LOCAL_NED or child_frame_id not in (
        MAV_FRAME_LOCAL_NED,
        MAV_FRAME_BODY_FRD,
    ):
        return None
    vel = vel_m_s
    if child_frame_id == MAV_FRAME_BODY_FRD:
        from quadtune.core.frames import ned_from_frd_s

        vel = ned_from_frd_s(q_ned_frd, vel_m_s)
    return LocalPosition(time_usec // 1000, pos_ned_m, vel, "odometry", quality != -1)


@dataclass(frozen=True)
class AttitudeQuat:
    """ATTITUDE_QUATERNION: q_ned_frd (w, x, y, z) and body rates (rad/s, FRD)."""

    time_boot_ms: int
    q_ned_frd: tuple[float, float, float, float]
    omega_frd_rad_s: tuple[float, float, float]


@dataclass(frozen=True)
class ModeReport:
    """CURRENT_MODE: the autopilot's mode as soon as it changes (its HEARTBEAT trails by up to
    a second on PX4, which keeps that stream at 1 Hz)."""

    system: int
    component: int
    custom_mode: int


@dataclass(frozen=True)
class CommandAck:
    command: int
    result: int


@dataclass(frozen=True)
class ExtendedState:
    """EXTENDED_SYS_STATE: MAV_LANDED_STATE (1 on ground, 2 in air, 3 takeoff, 4 landing)."""

    landed_state: int


@dataclass(frozen=True)
class EstimatorStatus:
    """ESTIMATOR_STATUS flags (ESTIMATOR_STATUS_FLAGS bits) and the estimator's own 1-sigma
    position accuracy (m; NaN where the sender gives none)."""

    flags: int
    pos_horiz_accuracy_m: float = math.nan
    pos_vert_accuracy_m: float = math.nan

    @property
    def valid(self) -> bool:
        return (self.flags & ESTIMATOR_NEEDED) == ESTIMATOR_NEEDED and not (
            self.flags & ESTIMATOR_BAD
        )


Incoming = (
    VehicleHeartbeat
    | ModeReport
    | LocalPosition
    | AttitudeQuat
    | CommandAck
    | ExtendedState
    | EstimatorStatus
    | ParamValue
)


class OffboardLink(Protocol):
    """What ``fly`` needs from a transport. ``now()`` is the link's clock (s, monotonic)."""

    def now(self) -> float: ...

    def recv(self, timeout_s: float) -> Incoming | None: ...

    def set_target(self, system: int, component: int) -> None: ...

    def send_heartbeat(self, armed: bool) -> None: ...

    def send_attitude_target(
        self, q_ned_frd: tuple[float, float, float, float], thrust_norm: float
    ) -> None: ...

    def send_position_target(
        self,
        pos_ned_m: tuple[float, float, float],
        vel_ned_m_s: tuple[float, float, float] | None,
        yaw_rad: float,
    ) -> None: ...

    def send_command(self, command: int, *params: float) -> None: ...

    def request_param(self, name: str) -> None: ...

    def serve_params(self, server: Any) -> None: ...

    def close(self) -> None: ...


class MavutilOffboardLink:
    """A pymavlink connection (``udpin:``, ``udpout:``, ``tcp:``, serial) as an OffboardLink."""

    def __init__(self, url: str) -> None:
        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink import mavutil

        self.url = url
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                self._conn = mavutil.mavlink_connection(
                    url,
                    source_system=1,
                    source_component=MAV_COMP_ID_ONBOARD_COMPUTER,
                    autoreconnect=False,
                )
        except Exception as exc:  # pymavlink raises bare OSError/ValueError
            raise LinkError(f"{url}: cannot open the connection ({exc})") from None
        self._mav = self._conn.mav
        self._target = (1, 1)
        self._t0 = time.monotonic()
        self._port: Any = None

    def now(self) -> float:
        return time.monotonic()

    def _boot_ms(self) -> int:
        return int((time.monotonic() - self._t0) * 1000) & 0xFFFFFFFF

    def set_target(self, system: int, component: int) -> None:
        self._target = (system, component)
        self._mav.srcSystem = system  # a companion computer shares the vehicle's system id

    def serve_params(self, server: Any) -> None:
        from quadtune.mavlink.param_server import MavlinkParamPort

        self._port = MavlinkParamPort(server, self._mav, time.monotonic)

    def send_heartbeat(self, armed: bool) -> None:
        """Our 1 Hz heartbeat; base_mode mirrors the vehicle's armed flag (upload checks it)."""
        base = MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
        self._mav.heartbeat_send(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, base, 0, 4)

    def send_attitude_target(
        self, q_ned_frd: tuple[float, float, float, float], thrust_norm: float
    ) -> None:
        s, c = self._target
        self._mav.set_attitude_target_send(
            self._boot_ms(), s, c, ATT_TYPEMASK_IGNORE_RATES, q_ned_frd, 0.0, 0.0, 0.0, thrust_norm
        )

    def send_position_target(
        self,
        pos_ned_m: tuple[float, float, float],
        vel_ned_m_s: tuple[float, float, float] | None,
        yaw_rad: float,
    ) -> None:
        s, c = self._target
        mask = POS_TYPEMASK_POSITION_YAW if vel_ned_m_s is None else POS_TYPEMASK_POS_VEL_YAW
        vx, vy, vd = vel_ned_m_s or (0.0, 0.0, 0.0)
        x, y, d = pos_ned_m
        self._mav.set_position_target_local_ned_send(
            self._boot_ms(),
            s,
            c,
            MAV_FRAME_LOCAL_NED,
            mask,
            x,
            y,
            d,
            vx,
            vy,
            vd,
            0.0,
            0.0,
            0.0,
            yaw_rad,
            0.0,
        )

    def send_command(self, command: int, *params: float) -> None:
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        s, c = self._target
        self._mav.command_long_send(s, c, command, 0, *p[:7])

    def request_param(self, name: str) -> None:
        s, c = self._target
        self._mav.param_request_read_send(s, c, name.encode(), -1)

    def recv(self, timeout_s: float) -> Incoming | None:
        deadline = time.monotonic() + timeout_s
        while True:
            if self._port is not None:
                self._port.pump()
            left = deadline - time.monotonic()
            msg = self._conn.recv_match(blocking=left > 0, timeout=max(left, 0.0))
            if msg is None:
                if time.monotonic() >= deadline:
                    return None
                continue
            if self._port is not None and self._port.on_message(msg):
                continue
            out = self._decode(msg)
            if out is not None:
                return out

    def _decode(self, msg: Any) -> Incoming | None:
        kind = msg.get_type()
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "HEARTBEAT":
            if msg.type == MAV_TYPE_GCS or msg.autopilot == MAV_AUTOPILOT_INVALID:
                return None
            return VehicleHeartbeat(
                src[0], src[1], msg.base_mode, msg.custom_mode, msg.system_status
            )
        if src != self._target:
            return None
        if kind == "LOCAL_POSITION_NED":
            return LocalPosition(msg.time_boot_ms, (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz))
        if kind == "ODOMETRY":
            return odometry_position(
                msg.time_usec, msg.frame_id, msg.child_frame_id, (msg.x, msg.y, msg.z),
                tuple(msg.q), (msg.vx, msg.vy, msg.vz), getattr(msg, "quality", 0),
            )  # fmt: skip
        if kind == "ATTITUDE_QUATERNION":
            return AttitudeQuat(
                msg.time_boot_ms,
                (msg.q1, msg.q2, msg.q3, msg.q4),
                (msg.rollspeed, msg.pitchspeed, msg.yawspeed),
            )
        if kind == "COMMAND_ACK":
            return CommandAck(msg.command, msg.result)
        if kind == "CURRENT_MODE":
            return ModeReport(src[0], src[1], msg.custom_mode)
        if kind == "EXTENDED_SYS_STATE":
            return ExtendedState(msg.landed_state)
        if kind == "ESTIMATOR_STATUS":
            return EstimatorStatus(msg.flags, msg.pos_horiz_accuracy, msg.pos_vert_accuracy)
        if kind == "PARAM_VALUE":
            raw = _raw_param_value(bytes(msg.get_msgbuf()))
            return ParamValue(
                msg.param_id, raw, msg.param_type, msg.param_count, msg.param_index, src[0], src[1]
            )
        return None

    def close(self) -> None:
        self._conn.close()


class MavutilParamLink:
    """A second connection on which only the parameter server answers (``fly --serve URL``).

    For peers that cannot reach component 191 through the autopilot's MAVLink forwarding (PX4
    forwards between its links; the ``sitl`` stand-in does not). Non-blocking: :meth:`poll`.
    """

    def __init__(self, url: str, system: int, server: Any) -> None:
        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink import mavutil

        from quadtune.mavlink.param_server import MavlinkParamPort

        try:
            with contextlib.redirect_stdout(io.StringIO()):
                self._conn = mavutil.mavlink_connection(
                    url,
                    source_system=system,
                    source_component=MAV_COMP_ID_ONBOARD_COMPUTER,
                    autoreconnect=False,
                )
        except Exception as exc:
            raise LinkError(f"--serve {url}: cannot open the connection ({exc})") from None
        self._port = MavlinkParamPort(server, self._conn.mav, time.monotonic)

    def poll(self) -> None:
        """Answer every parameter request waiting on the socket, then send what is due."""
        while (msg := self._conn.recv_match(blocking=False)) is not None:
            self._port.on_message(msg)
        self._port.pump()

    def send_heartbeat(self, armed: bool) -> None:
        base = MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
        with contextlib.suppress(OSError):  # udpin: no peer yet
            self._conn.mav.heartbeat_send(
                MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, base, 0, 4
            )

    def close(self) -> None:
        self._conn.close()
