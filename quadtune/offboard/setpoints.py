"""The setpoint sender: the law's attitude setpoint (or stock PX4's position one) per sample.

:meth:`SetpointSender.step` turns a position sample into one SET_ATTITUDE_TARGET (with
``baseline="px4-position"`` a SET_POSITION_TARGET_LOCAL_NED along the curve instead), timed and
recorded for fly's ULog; :meth:`SetpointSender.resend_if_due` keeps at least
:data:`MIN_SETPOINT_RATE_HZ` going out between samples. After :attr:`SetpointSender.stopped`
nothing is sent at all.
"""

from __future__ import annotations

import math
import time
from typing import Any, Literal

from quadtune.core.offboard import OffboardCommand, OffboardLaw
from quadtune.core.trajectory import Curve
from quadtune.mavlink import offboard as ob
from quadtune.ulog.fly_log import FlightRecord, law_row

__all__ = ["Baseline", "MIN_SETPOINT_RATE_HZ", "SetpointSender"]

Baseline = Literal["law", "px4-position"]
MIN_SETPOINT_RATE_HZ = 50.0


class SetpointSender:
    """Sends on ``link``; ``law`` is set once the hover thrust and the lag are known."""

    def __init__(
        self, link: ob.OffboardLink, rec: FlightRecord, curve: Curve, baseline: Baseline = "law"
    ) -> None:
        self.link = link
        self.rec = rec
        self.curve = curve
        self.baseline = baseline
        self.law: OffboardLaw | None = None
        self.sent = 0
        self.stopped = False
        self.last_cmd: OffboardCommand | None = None
        self.last_pos_sp: Any = None
        self.last_send = -math.inf
        self.latencies: list[float] = []  # compute-and-send time of each step [s]

    def send(self, cmd: OffboardCommand | None, pos_sp: Any = None) -> None:
        """A position setpoint ``(pos, vel, yaw)`` if given, else the attitude command."""
        if self.stopped:  # nothing is streamed after a stop
            return
        if pos_sp is not None:
            self.link.send_position_target(*pos_sp)
        elif cmd is not None:
            self.link.send_attitude_target(cmd.q_ned_frd, cmd.thrust_norm)
        self.sent += 1
        self.last_send = self.link.now()

    def step(self, p: ob.LocalPosition, engaged: bool) -> None:
        """Compute and send the setpoint for the position sample ``p``."""
        assert self.law is not None
        t_in = time.perf_counter()
        now = self.link.now()
        # the law integrates on the vehicle's clock (time_boot_ms), not on arrival times
        cmd = self.law.step(p.time_boot_ms / 1000.0, p.pos_ned_m, p.vel_ned_m_s)
        pos_sp = self.baseline_setpoint(p) if self.baseline == "px4-position" else None
        self.send(cmd, pos_sp)
        self.latencies.append(time.perf_counter() - t_in)
        self.last_cmd = cmd
        self.last_pos_sp = pos_sp
        self.rec.law.append(law_row(now, p.pos_ned_m, p.vel_ned_m_s, cmd, engaged))

    def baseline_setpoint(self, p: ob.LocalPosition) -> tuple[Any, Any, float]:
        """Stock-PX4 flying: the nearest curve point at z_ref, with v_ref along the tangent."""
        from quadtune.core.offboard import path_setpoint

        assert self.law is not None
        pc = self.law.position
        (fx, fy), (tx, ty) = path_setpoint(self.curve, pc.sigma, *p.pos_ned_m[:2])
        z_ref, v_ref = pc.field.refs_s(fx, fy)
        return (fx, fy, -z_ref), (tx * v_ref, ty * v_ref, 0.0), math.radians(pc.movement.yaw_deg)

    def due(self, rate_hz: float = MIN_SETPOINT_RATE_HZ) -> bool:
        """``1 / rate_hz`` or more since the last setpoint went out."""
        return self.link.now() - self.last_send >= 1.0 / rate_hz

    def resend_if_due(self) -> None:
        """Keep at least MIN_SETPOINT_RATE_HZ between position samples."""
        if self.due() and self.last_cmd:
            self.send(self.last_cmd, self.last_pos_sp)
