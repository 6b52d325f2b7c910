"""PX4's commander, reduced to what an off-board client meets: arming, modes and their rules.

- Modes are PX4 ``nav_state`` values (:data:`MODES`). A mode change is refused (DENIED) when
  its preconditions fail: OFFBOARD needs a setpoint stream that has lasted ``warmup_s`` with
  gaps under :data:`STREAM_GAP_S` and is still fresh (PX4: a valid off-board signal).
- In OFFBOARD, no setpoint for ``COM_OF_LOSS_T`` falls back to HOLD (AUTO_LOITER).
- Arming is refused in the air and in OFFBOARD without a stream; disarming in the air needs
  ``force``. After landing it disarms by itself after ``COM_DISARM_LAND``, and an armed vehicle
  that never took off after ``COM_DISARM_PRFLT`` (0 disables either).
- Land detection (PX4 ``MulticopterLandDetector``, simplified): landed when near the ground,
  slow (< ``LNDMC_Z_VEL_MAX`` vertically, < 1.5 m/s horizontally) with low thrust for
  ``LNDMC_TRIG_TIME``; in the air as soon as that fails.

Every change is an :class:`Event` with its simulated time, so a flight can be told afterwards.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from quadtune.core.params import Px4

NAV_POSCTL, NAV_AUTO_LOITER, NAV_OFFBOARD, NAV_AUTO_TAKEOFF, NAV_AUTO_LAND = 2, 4, 14, 17, 18
MODES = {
    NAV_POSCTL: "POSCTL",
    NAV_AUTO_LOITER: "AUTO_LOITER",
    NAV_OFFBOARD: "OFFBOARD",
    NAV_AUTO_TAKEOFF: "AUTO_TAKEOFF",
    NAV_AUTO_LAND: "AUTO_LAND",
}
ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED = 0, 1, 2, 3  # MAV_RESULT numbering
STREAM_GAP_S = 0.5  # a setpoint gap longer than this breaks the stream (PX4: ~2 Hz minimum)
GROUND_HEIGHT_M = 0.05
XY_VEL_LANDED_M_S = 1.5


@dataclass(frozen=True)
class Event:
    """Something the commander did or refused, at simulated time ``t_s``; level as syslog."""

    t_s: float
    text: str
    level: int = 6  # 6 info, 4 warning, 3 error


@dataclass
class Commander:
    """Arming state, mode and the rules between them; times are simulated seconds."""

    p: Px4
    warmup_s: float = 1.0
    armed: bool = False
    nav_state: int = NAV_POSCTL
    landed: bool = True
    armed_at_s: float | None = None
    took_off: bool = False
    events: list[Event] = field(default_factory=list)
    sp_last_s: float = -math.inf
    sp_stream_start_s: float = -math.inf
    _maybe_landed_since: float | None = None
    _landed_since: float | None = None

    def say(self, t_s: float, text: str, level: int = 6) -> None:
        self.events.append(Event(t_s, text, level))

    # --- setpoint stream ---------------------------------------------------------------------

    def note_setpoint(self, t_s: float) -> None:
        """An off-board setpoint arrived (any kind)."""
        if t_s - self.sp_last_s > STREAM_GAP_S:
            self.sp_stream_start_s = t_s
        self.sp_last_s = t_s

    def stream_valid(self, t_s: float) -> bool:
        return (
            t_s - self.sp_last_s <= STREAM_GAP_S
            and self.sp_last_s - self.sp_stream_start_s >= self.warmup_s
        )

    # --- commands ----------------------------------------------------------------------------

    def set_mode(self, t_s: float, nav_state: int, source: str) -> int:
        """Switch to ``nav_state`` if allowed; a MAV_RESULT value."""
        if nav_state not in MODES:
            self.say(t_s, f"mode {nav_state} not supported (from {source})", 4)
            return UNSUPPORTED
        if nav_state == NAV_OFFBOARD and not self.stream_valid(t_s):
            self.say(t_s, f"OFFBOARD refused: no setpoint stream (from {source})", 4)
            return DENIED
        if nav_state != self.nav_state:
            self.say(t_s, f"mode {MODES[self.nav_state]} -> {MODES[nav_state]} (from {source})")
            self.nav_state = nav_state
        return ACCEPTED

    def arm(self, t_s: float, arm: bool, force: bool, source: str) -> int:
        if arm == self.armed:
            return ACCEPTED
        if arm:
            if not self.landed and not force:
                self.say(t_s, f"arming refused: in the air (from {source})", 4)
                return DENIED
            if self.nav_state == NAV_OFFBOARD and not self.stream_valid(t_s):
                self.say(t_s, f"arming refused: OFFBOARD without setpoints (from {source})", 4)
                return DENIED
            self.armed, self.armed_at_s, self.took_off = True, t_s, False
            self.say(t_s, f"armed (from {source})")
            return ACCEPTED
        if not self.landed and not force:
            self.say(t_s, f"disarming refused: in the air (from {source})", 4)
            return DENIED
        self._disarm(t_s, f"disarmed (from {source})")
        return ACCEPTED

    def _disarm(self, t_s: float, why: str) -> None:
        self.armed, self.armed_at_s = False, None
        self.say(t_s, why)

    # --- periodic rules ----------------------------------------------------------------------

    def update(self, t_s: float, height_m: float, vel_ned_m_s: tuple[float, float, float],
               thrust_norm: float) -> None:  # fmt: skip
        """Land detection, off-board loss and automatic disarming at time ``t_s``."""
        self._detect_landing(t_s, height_m, vel_ned_m_s, thrust_norm)
        if self.nav_state == NAV_OFFBOARD and t_s - self.sp_last_s > self.p.COM_OF_LOSS_T:
            self.say(t_s, f"offboard setpoints lost for > {self.p.COM_OF_LOSS_T:g} s: HOLD", 4)
            self.nav_state = NAV_AUTO_LOITER
        if not self.armed or self._landed_since is None:
            return
        landed_for = t_s - self._landed_since
        armed_for = t_s - (self.armed_at_s if self.armed_at_s is not None else t_s)
        if self.took_off and 0 < self.p.COM_DISARM_LAND <= landed_for:
            self._disarm(t_s, "disarmed after landing")
        elif not self.took_off and 0 < self.p.COM_DISARM_PRFLT <= armed_for:
            self._disarm(t_s, f"disarmed: no takeoff within {self.p.COM_DISARM_PRFLT:g} s")

    def _detect_landing(self, t_s: float, height_m: float, vel: tuple[float, float, float],
                        thrust_norm: float) -> None:  # fmt: skip
        p = self.p
        low_thrust = thrust_norm <= p.MPC_THR_MIN + 0.3 * (p.MPC_THR_HOVER - p.MPC_THR_MIN)
        maybe = (not self.armed) or (
            height_m < GROUND_HEIGHT_M
            and abs(vel[2]) < p.LNDMC_Z_VEL_MAX
            and math.hypot(vel[0], vel[1]) < XY_VEL_LANDED_M_S
            and low_thrust
        )
        if not maybe:
            self._maybe_landed_since = None
            if self.landed:
                self.landed, self._landed_since = False, None
                if self.armed:
                    self.took_off = True
                    self.say(t_s, "takeoff detected")
            return
        if self._maybe_landed_since is None:
            self._maybe_landed_since = t_s
        if not self.landed and (
            not self.armed or t_s - self._maybe_landed_since >= p.LNDMC_TRIG_TIME
        ):
            self.landed, self._landed_since = True, t_s
            self.say(t_s, "landing detected")
        elif self.landed and self._landed_since is None:
            self._landed_since = t_s
