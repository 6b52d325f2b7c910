"""The link pump: receive one message at a time and keep what is known about the vehicle.

:class:`LinkPump` updates the vehicle's state from each message (heartbeat mode and arming,
position from the configured source, attitude, landed state, estimator flags, acks, parameter
values), records the state changes for fly's ULog, keeps our own heartbeat going at 1 Hz on
the link (and on the parameter clients' link) and, after each message, runs the hooks in
``on_receive`` (the live parameters' changes).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from quadtune.core.frames import euler_from_quat_s
from quadtune.mavlink import offboard as ob
from quadtune.mavlink.link import ParamValue
from quadtune.offboard.stop import FlightStop
from quadtune.ulog.fly_log import FlightRecord

__all__ = ["LinkPump"]

#: Our own heartbeat goes out at least this often [s].
OWN_HEARTBEAT_S = 1.0


class LinkPump:
    """What the vehicle's stream says, kept current by :meth:`pump`."""

    def __init__(
        self,
        link: ob.OffboardLink,
        rec: FlightRecord,
        position_source: str,
        stop_flag: dict[str, str] | None = None,
    ) -> None:
        self.link = link
        self.rec = rec
        self.position_source = position_source
        self.flag = stop_flag if stop_flag is not None else {}
        self.hb: ob.VehicleHeartbeat | None = None
        self.pos: ob.LocalPosition | None = None
        self.pos_t = -math.inf
        self.pos_count = 0
        self.att: ob.AttitudeQuat | None = None
        self.landed: bool | None = None
        self.estimate_ok = True
        self.estimate_detail = ""
        self.accuracy_m = (math.nan, math.nan)  # the estimator's horizontal, vertical 1-sigma
        self.acks: dict[int, int] = {}
        self.params: dict[str, ParamValue] = {}
        #: Set once the law flies: ESTIMATOR_STATUS no longer follows only the latest sample.
        self.engaged = False
        self.param_link: Any = None  # a second link serving parameter clients, polled here
        self.on_receive: list[Callable[[], None]] = []
        self.last_own_hb = -math.inf

    @property
    def armed(self) -> bool:
        return self.hb is not None and self.hb.armed

    def yaw_rad(self) -> float:
        """The vehicle's heading from its latest attitude (0 before any)."""
        if self.att is None:
            return 0.0
        return euler_from_quat_s(*self.att.q_ned_frd)[2]

    def pump(self, timeout_s: float) -> ob.Incoming | None:
        """Receive one message (or time out) and update the vehicle state from it."""
        self._own_heartbeat()
        msg = self.link.recv(timeout_s)
        now = self.link.now()
        if isinstance(msg, ob.LocalPosition) and msg.source != self.position_source:
            return None  # the other position message: not the one fly flies on
        self._update(msg, now)
        for hook in self.on_receive:
            hook()
        return msg

    def _own_heartbeat(self) -> None:
        now = self.link.now()
        if now - self.last_own_hb >= OWN_HEARTBEAT_S:
            self.link.send_heartbeat(self.armed)
            if self.param_link is not None:
                self.param_link.send_heartbeat(self.armed)
            self.last_own_hb = now
        if self.param_link is not None:
            self.param_link.poll()

    def _update(self, msg: ob.Incoming | None, now: float) -> None:
        if isinstance(msg, ob.VehicleHeartbeat):
            self._heartbeat(msg, now)
        elif isinstance(msg, ob.ModeReport):
            self._mode_report(msg, now)
        elif isinstance(msg, ob.LocalPosition):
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
            self.estimate_ok = msg.valid and (self.estimate_ok or not self.engaged)
            self.accuracy_m = (msg.pos_horiz_accuracy_m, msg.pos_vert_accuracy_m)
        elif isinstance(msg, ob.CommandAck):
            self.acks[msg.command] = msg.result
        elif isinstance(msg, ParamValue):
            self.params[msg.name] = msg

    def _heartbeat(self, msg: ob.VehicleHeartbeat, now: float) -> None:
        """The first autopilot heard is ours; its mode or arming changes are recorded."""
        hb = self.hb
        if hb is not None and (msg.system, msg.component) != (hb.system, hb.component):
            return
        if hb is None or (msg.custom_mode, msg.armed) != (hb.custom_mode, hb.armed):
            nav = msg.nav_state
            self.rec.status.append((now, 255 if nav is None else nav, int(msg.armed)))
        self.hb = msg

    def _mode_report(self, msg: ob.ModeReport, now: float) -> None:
        """CURRENT_MODE of our autopilot: its mode before the next heartbeat says it."""
        hb = self.hb
        ours = hb is not None and (msg.system, msg.component) == (hb.system, hb.component)
        if ours and hb is not None and msg.custom_mode != hb.custom_mode:
            self.hb = replace(hb, custom_mode=msg.custom_mode)
            nav = self.hb.nav_state
            self.rec.status.append((now, 255 if nav is None else nav, int(hb.armed)))

    def wait(self, seconds: float, until: Callable[[], bool] | None = None) -> bool:
        """Pump for ``seconds`` or until ``until()``; True if ``until`` became true."""
        end = self.link.now() + seconds
        while (left := end - self.link.now()) > 0:
            self.pump(min(left, 0.02))
            self.check_signal()
            if until is not None and until():
                return True
        return until is not None and until()

    def check_signal(self) -> None:
        """Stop with ``interrupted`` once SIGINT/SIGTERM was received."""
        if "signal" in self.flag:
            raise FlightStop("interrupted", f"{self.flag['signal']} received")
