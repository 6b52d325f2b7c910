"""An in-memory PX4 for unit tests of ``fly``: an :class:`OffboardLink` on a virtual clock.

:class:`FakePX4` is a point-mass quadrotor behind PX4's rules (:mod:`quadtune.px4.rules`, the
same the stand-in follows): disarmed it takes any mode; armed, a mode it cannot run under
``setup`` (OFFBOARD before setpoints have streamed for ``stream_needed_s``, HOLD without a
global position, POSCTL without manual control) is ACCEPTED, then TEMPORARILY_REJECTED (every
DO_SET_MODE gets both acks, as from PX4); armed, an off-board loss longer than ``of_loss_s``
fails over to the mode COM_OBL_RC_ACT names (POSCTL) and OFFBOARD resumes by itself when
setpoints do; ``refuse_offboard`` makes OFFBOARD FAILED always; setpoints are ignored
outside OFFBOARD; streams come at the requested
intervals (HEARTBEAT at 1 Hz unless ``heartbeat_settable``). Its attitude follows the command
with a first-order lag ``att_lag_s`` (PX4's attitude loop), it has linear drag and a true hover
thrust that differs from the advertised MPC_THR_HOVER. Faults: a pilot takeover at a time,
position dropouts, an estimate flagged invalid, a constant push.

``FakeOffboardLink.recv(timeout)`` advances the virtual clock in ``dt_s`` steps until a message
is due or the timeout passes, so waiting costs no wall time and timing is exact.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from quadtune.core.frames import euler_from_quat_s
from quadtune.core.params import G_M_S2, Px4
from quadtune.mavlink import offboard as ob
from quadtune.mavlink.link import ParamValue
from quadtune.mavlink.params import INT32, REAL32, encode
from quadtune.px4 import modes, rules
from quadtune.px4.nav_state import NAV_OFFBOARD

Vec3 = tuple[float, float, float]


@dataclass
class FakePX4:
    """The vehicle and its PX4 rules (SI, NED). Times are virtual seconds."""

    mass_kg: float = 1.0
    hover_true: float = 0.49
    params: dict[str, tuple[int, float]] = field(
        default_factory=lambda: {
            "MPC_THR_HOVER": (REAL32, 0.5),
            "SENS_EN_GPSSIM": (INT32, 1),
            "SYS_HITL": (INT32, 0),
            "MC_ROLL_P": (REAL32, 4.0),  # 1 / att_lag_s
            "MC_PITCH_P": (REAL32, 4.0),
        }
    )
    drag_n_s_m: float = 1.0
    att_lag_s: float = 0.25
    of_loss_s: float = Px4.COM_OF_LOSS_T
    stream_needed_s: float = rules.OFFBOARD_WARMUP_S
    obl_action: int = Px4.COM_OBL_RC_ACT
    setup: rules.Setup = rules.RUN_SIH_STOCK  # HOLD granted in flight (run-sih --stock)
    heartbeat_settable: bool = True
    pos: Vec3 = (-0.65, 0.2, 0.0)
    mode: int = ob.px4_mode(ob.PX4_MAIN_POSCTL)
    armed: bool = False
    takeover_at_s: float | None = None
    dropouts_s: tuple[tuple[float, float], ...] = ()
    estimate_bad_at_s: float | None = None
    push_ned_m_s2: Vec3 = (0.0, 0.0, 0.0)
    refuse_offboard: bool = False
    t: float = 0.0
    dt_s: float = 0.002
    intervals_s: dict[int, float] = field(
        default_factory=lambda: {
            ob.MSG_HEARTBEAT: 1.0,
            ob.MSG_LOCAL_POSITION_NED: 1 / 30,
            ob.MSG_ATTITUDE_QUATERNION: 1 / 50,
            ob.MSG_EXTENDED_SYS_STATE: 1 / 5,
            ob.MSG_ESTIMATOR_STATUS: 1 / 5,
            ob.MSG_ODOMETRY: 1 / 30,
        }
    )
    odometry_failed_at_s: float | None = None  # ODOMETRY quality -1 from then on
    events: list[tuple[float, str]] = field(default_factory=list)
    received: list[tuple[float, str, int]] = field(default_factory=list)  # (t, kind, mode)

    def __post_init__(self) -> None:
        self.vel: Vec3 = (0.0, 0.0, 0.0)
        self.att: Vec3 = (0.0, 0.0, 0.0)
        self.landed = self.pos[2] >= 0.0
        self._next = dict.fromkeys(self.intervals_s, 0.0)
        self._sp: tuple[str, Any] | None = None
        self._sp_first: float | None = None
        self._sp_last = -math.inf
        self._hold: Vec3 = self.pos
        self.intended = self.mode
        self.failsafe = False
        self.out: deque[ob.Incoming] = deque()

    # --- what the adapter sends ---------------------------------------------------------------

    def on_setpoint(self, kind: str, value: Any) -> None:
        self.received.append((self.t, kind, self.mode))
        if self.t - self._sp_last > rules.STREAM_GAP_S:
            self._sp_first = self.t
        self._sp_last = self.t
        self._sp = (kind, value)

    def on_command(self, command: int, params: tuple[float, ...]) -> None:
        self.received.append((self.t, f"command {command}", self.mode))
        result = ob.MAV_RESULT_ACCEPTED
        if command == ob.CMD_SET_MESSAGE_INTERVAL:
            msg_id, interval_us = int(params[0]), params[1]
            if msg_id == ob.MSG_HEARTBEAT and not self.heartbeat_settable:
                result = 3  # MAV_RESULT_UNSUPPORTED
            elif interval_us > 0:
                self.intervals_s[msg_id] = interval_us / 1e6
        elif command == ob.CMD_DO_SET_MODE:
            mode = ob.px4_mode(int(params[1]), int(params[2]))
            nav = modes.nav_state_of(int(params[1]), int(params[2]))
            self.out.append(ob.CommandAck(command, ob.MAV_RESULT_ACCEPTED))  # PX4 acks twice
            if int(params[1]) == ob.PX4_MAIN_OFFBOARD and self.refuse_offboard:
                result = 4  # MAV_RESULT_FAILED
            elif nav is not None and rules.mode_refusal(
                nav, self.armed, self.setup, self._offboard_ok()
            ):
                result = 1  # MAV_RESULT_TEMPORARILY_REJECTED
            else:
                self.intended, self.failsafe = mode, False
                self._set_mode(mode, "command")
        elif command == ob.CMD_COMPONENT_ARM_DISARM:
            self.armed = params[0] > 0.5
            self.events.append((self.t, f"armed={self.armed}"))
        elif command == ob.CMD_NAV_LAND:
            self._set_mode(ob.px4_mode(ob.PX4_MAIN_AUTO, ob.PX4_SUB_LAND), "command")
        self.out.append(ob.CommandAck(command, result))

    def _offboard_ok(self) -> bool:
        if self.refuse_offboard or self._sp_first is None:
            return False
        return rules.stream_valid(self.t, self._sp_last, self._sp_first, self.stream_needed_s)

    def _set_mode(self, mode: int, by: str) -> None:
        if mode != self.mode:
            self.events.append((self.t, f"mode {mode:#x} by {by}"))
            self._hold = self.pos
        self.mode = mode

    def param_reply(self, name: str) -> None:
        if name in self.params:
            ptype, value = self.params[name]
            names = list(self.params)
            raw = encode(value if ptype == REAL32 else int(value), ptype)
            self.out.append(ParamValue(name, raw, ptype, len(names), names.index(name), 1, 1))

    # --- the simulation -----------------------------------------------------------------------

    def step(self) -> None:
        """Advance ``dt_s``: rules, dynamics, then the streams that fell due."""
        self.t += self.dt_s
        main = (self.mode >> 16) & 0xFF
        if self.takeover_at_s is not None and self.t >= self.takeover_at_s:
            self.takeover_at_s = None
            self._set_mode(ob.px4_mode(ob.PX4_MAIN_POSCTL), "pilot")
        self._offboard_failsafe(main)
        self._dynamics()
        self._emit()

    def _offboard_failsafe(self, main: int) -> None:
        """Armed and meant to be in OFFBOARD: fail over on a loss, back when setpoints resume."""
        if not self.armed or self.intended != ob.px4_mode(ob.PX4_MAIN_OFFBOARD):
            return
        if main == ob.PX4_MAIN_OFFBOARD and rules.offboard_lost(
            self.t, self._sp_last, self.of_loss_s
        ):
            nav = rules.offboard_loss_failover(self.obl_action)
            self.failsafe = True
            self._set_mode(modes.custom_mode_of(nav), "offboard loss")
        elif self.failsafe and self._offboard_ok():
            self.failsafe = False
            self._set_mode(modes.custom_mode_of(NAV_OFFBOARD), "setpoints resumed")

    def _command(self) -> tuple[Vec3, float]:
        """Attitude (rad) and normalised thrust the active mode asks for."""
        main = (self.mode >> 16) & 0xFF
        sub = (self.mode >> 24) & 0xFF
        if main == ob.PX4_MAIN_OFFBOARD and self._sp is not None:
            kind, value = self._sp
            if kind == "attitude":
                q, thr = value
                return euler_from_quat_s(*q), thr
            pos_sp, vel_sp, yaw = value
            return self._position_control(pos_sp, vel_sp or (0.0, 0.0, 0.0), yaw)
        if main == ob.PX4_MAIN_AUTO and sub == ob.PX4_SUB_LAND:
            x, y, _ = self._hold
            return self._position_control((x, y, self.pos[2]), (0.0, 0.0, 0.5), self.att[2])
        return self._position_control(self._hold, (0.0, 0.0, 0.0), self.att[2])

    def _position_control(self, pos_sp: Vec3, vel_sp: Vec3, yaw: float) -> tuple[Vec3, float]:
        acc = [2.0 * (pos_sp[i] - self.pos[i]) + 3.0 * (vel_sp[i] - self.vel[i]) for i in range(3)]
        tn, te, td = acc[0], acc[1], acc[2] - G_M_S2
        u = math.sqrt(tn * tn + te * te + td * td)
        sy, cy = math.sin(yaw), math.cos(yaw)
        roll = math.asin(max(-1.0, min(1.0, (-sy * tn + cy * te) / u)))
        pitch = math.atan2(-(cy * tn + sy * te), -td)
        return (roll, pitch, yaw), self.hover_true * u / G_M_S2

    def _dynamics(self) -> None:
        (r_c, p_c, y_c), thr = self._command()
        if not self.armed:
            thr = 0.0
        k = self.dt_s / self.att_lag_s
        r, p, y = self.att
        dy = math.atan2(math.sin(y_c - y), math.cos(y_c - y))
        self.att = (r + (r_c - r) * k, p + (p_c - p) * k, y + dy * k)
        r, p, y = self.att
        a_thr = thr / self.hover_true * G_M_S2  # thrust per kg, along -z body
        cr, sr, cp, sp, cy, sy = (
            math.cos(r),
            math.sin(r),
            math.cos(p),
            math.sin(p),
            math.cos(y),
            math.sin(y),
        )
        bz = (cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr)  # R e3
        c = self.drag_n_s_m / self.mass_kg
        acc = [
            -a_thr * bz[i] - c * self.vel[i] + self.push_ned_m_s2[i] + (G_M_S2 if i == 2 else 0.0)
            for i in range(3)
        ]
        vel = tuple(self.vel[i] + acc[i] * self.dt_s for i in range(3))
        pos = tuple(self.pos[i] + vel[i] * self.dt_s for i in range(3))
        if pos[2] >= 0.0:  # the ground
            pos, vel = (pos[0], pos[1], 0.0), (0.0, 0.0, 0.0)
            if not self.landed:
                self.landed = True
                if (self.mode >> 16) & 0xFF == ob.PX4_MAIN_AUTO:
                    self.armed = False  # PX4 disarms after landing
        elif pos[2] < -0.05:
            self.landed = False
        self.pos, self.vel = pos, vel  # type: ignore[assignment]

    def _due(self, msg_id: int) -> bool:
        if self.t + 1e-9 < self._next[msg_id]:
            return False
        self._next[msg_id] = self.t + self.intervals_s[msg_id]
        return True

    def _emit(self) -> None:
        ms = int(self.t * 1000)
        if self._due(ob.MSG_HEARTBEAT):
            base = ob.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0
            self.out.append(ob.VehicleHeartbeat(1, 1, base | 1, self.mode, 4))
        lost = any(t0 <= self.t < t1 for t0, t1 in self.dropouts_s)
        if self._due(ob.MSG_LOCAL_POSITION_NED) and not lost:
            self.out.append(ob.LocalPosition(ms, self.pos, self.vel))
        from quadtune.core.frames import frd_from_ned_s, quat_from_euler

        q = quat_from_euler(self.att)
        qt = (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
        if self._due(ob.MSG_ATTITUDE_QUATERNION):
            self.out.append(ob.AttitudeQuat(ms, qt, (0.0, 0.0, 0.0)))
        if self._due(ob.MSG_ODOMETRY) and not lost:
            vb = frd_from_ned_s(qt, self.vel)  # PX4 sends the body-frame velocity
            failed = self.odometry_failed_at_s is not None and self.t >= self.odometry_failed_at_s
            odo = ob.odometry_position(
                int(self.t * 1e6), ob.MAV_FRAME_LOCAL_NED, ob.MAV_FRAME_BODY_FRD, self.pos, qt,
                (float(vb[0]), float(vb[1]), float(vb[2])), -1 if failed else 100,
            )  # fmt: skip
            assert odo is not None
            self.out.append(odo)
        if self._due(ob.MSG_EXTENDED_SYS_STATE):
            landed = ob.LANDED_ON_GROUND if self.landed else ob.LANDED_IN_AIR
            self.out.append(ob.ExtendedState(landed))
        if self._due(ob.MSG_ESTIMATOR_STATUS):
            bad = self.estimate_bad_at_s is not None and self.t >= self.estimate_bad_at_s
            self.out.append(ob.EstimatorStatus(47 | (1024 if bad else 0)))

    @property
    def height_m(self) -> float:
        return -self.pos[2]


class FakeOffboardLink:
    """An :class:`~quadtune.mavlink.offboard.OffboardLink` wired to a :class:`FakePX4`."""

    def __init__(self, vehicle: FakePX4) -> None:
        self.vehicle = vehicle
        self.server: Any = None
        self.sent: list[tuple[float, str]] = []
        self.closed = False
        self.scheduled: list[tuple[float, Any]] = []  # (t_s, callable(link)) run once
        self._now = vehicle.t

    def at(self, t_s: float, action: Any) -> None:
        """Run ``action(link)`` once the virtual clock reaches ``t_s`` (e.g. a PARAM_SET)."""
        self.scheduled.append((t_s, action))
        self.scheduled.sort(key=lambda a: a[0])

    def now(self) -> float:
        return max(self._now, self.vehicle.t)

    def recv(self, timeout_s: float) -> ob.Incoming | None:
        """The next message; time passes in whole simulation steps up to the deadline."""
        v = self.vehicle
        deadline = self.now() + max(timeout_s, 0.0)
        while not v.out:
            if v.t + v.dt_s > deadline + 1e-12:
                self._now = deadline  # waited without a message
                return None
            v.step()
            while self.scheduled and self.scheduled[0][0] <= v.t:
                self.scheduled.pop(0)[1](self)
        self._now = max(self._now, v.t)
        return v.out.popleft()

    def set_target(self, system: int, component: int) -> None:
        pass

    def send_heartbeat(self, armed: bool) -> None:
        self.sent.append((self.vehicle.t, "heartbeat"))

    def send_attitude_target(self, q_ned_frd: Any, thrust_norm: float) -> None:
        self.sent.append((self.vehicle.t, "attitude"))
        self.vehicle.on_setpoint("attitude", (tuple(q_ned_frd), thrust_norm))

    def send_position_target(
        self, pos_ned_m: Vec3, vel_ned_m_s: Vec3 | None, yaw_rad: float
    ) -> None:
        self.sent.append((self.vehicle.t, "position"))
        self.vehicle.on_setpoint("position", (pos_ned_m, vel_ned_m_s, yaw_rad))

    def send_command(self, command: int, *params: float) -> None:
        self.sent.append((self.vehicle.t, f"command {command}"))
        self.vehicle.on_command(command, tuple(params) + (0.0,) * (7 - len(params)))

    def request_param(self, name: str) -> None:
        self.sent.append((self.vehicle.t, f"param {name}"))
        self.vehicle.param_reply(name)

    def serve_params(self, server: Any) -> None:
        self.server = server

    def close(self) -> None:
        self.closed = True
