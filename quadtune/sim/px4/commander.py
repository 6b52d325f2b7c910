"""PX4's commander, reduced to what an off-board client meets: arming, modes and their rules.

- Modes are PX4 ``nav_state`` values (:data:`MODES`); the rules are :mod:`quadtune.px4.rules`.
  Disarmed, any mode is taken. Armed, a mode the vehicle cannot run is TEMPORARILY_REJECTED
  (PX4 ACCEPTs the command first): OFFBOARD without a setpoint stream that has lasted
  ``warmup_s`` with gaps under :data:`STREAM_GAP_S` and is still fresh (PX4: a valid off-board
  signal), HOLD without a global position, POSCTL without manual control
  (:attr:`Commander.setup`).
- PX4 keeps the mode the user intended (:attr:`Commander.intended`) apart from the one it runs:
  when armed in OFFBOARD, no setpoint for ``COM_OF_LOSS_T`` fails over to the mode
  ``COM_OBL_RC_ACT`` names (POSCTL), and OFFBOARD resumes by itself when the stream is back.
  On disarm a flight-only mode (AUTO_LAND) reverts to the mode intended before it.
- Boots in AUTO_LOITER, as PX4 does.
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
from quadtune.px4 import rules
from quadtune.px4.nav_state import (
    NAV_ALTCTL,
    NAV_AUTO_LAND,
    NAV_AUTO_LOITER,
    NAV_AUTO_TAKEOFF,
    NAV_OFFBOARD,
    NAV_POSCTL,
    NAV_STATE_NAMES,
)

#: The modes the stand-in flies (PX4 nav_state -> name).
MODES = {n: NAV_STATE_NAMES[n] for n in (NAV_ALTCTL, NAV_POSCTL, NAV_AUTO_LOITER, NAV_OFFBOARD,
                                          NAV_AUTO_TAKEOFF, NAV_AUTO_LAND)}  # fmt: skip
ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED = 0, 1, 2, 3  # MAV_RESULT numbering
STREAM_GAP_S = rules.STREAM_GAP_S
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
    warmup_s: float = rules.OFFBOARD_WARMUP_S
    setup: rules.Setup = rules.RUN_SIH_DEFAULT
    armed: bool = False
    nav_state: int = NAV_AUTO_LOITER
    intended: int = NAV_AUTO_LOITER
    intended_before: int = NAV_AUTO_LOITER
    failsafe: bool = False
    landed: bool = True
    armed_at_s: float | None = None
    took_off: bool = False
    events: list[Event] = field(default_factory=list)
    sp_last_s: float = -math.inf
    sp_stream_start_s: float = -math.inf
    manual_last_s: float = -math.inf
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
        return rules.stream_valid(t_s, self.sp_last_s, self.sp_stream_start_s, self.warmup_s)

    def note_manual_control(self, t_s: float) -> None:
        """A MAVLink MANUAL_CONTROL arrived."""
        self.manual_last_s = t_s

    def _setup_now(self, t_s: float) -> rules.Setup:
        """The setup with manual control as COM_RC_IN_MODE admits the sources present now."""
        mavlink = t_s - self.manual_last_s <= rules.MANUAL_CONTROL_TIMEOUT_S
        rc = self.setup.manual_control
        present = rules.manual_control_present(self.p.COM_RC_IN_MODE, rc, mavlink)
        return rules.Setup(self.setup.global_position, present)

    # --- commands ----------------------------------------------------------------------------

    def set_mode(self, t_s: float, nav_state: int, source: str) -> int:
        """Switch to ``nav_state`` if allowed; a MAV_RESULT value."""
        if nav_state not in MODES:
            self.say(t_s, f"mode {nav_state} not supported (from {source})", 4)
            return UNSUPPORTED
        setup = self._setup_now(t_s)
        why = rules.mode_refusal(nav_state, self.armed, setup, self.stream_valid(t_s))
        if why is not None:
            self.say(t_s, f"switching to {MODES[nav_state]} is currently not available: {why} "
                          f"(from {source})", 4)  # fmt: skip
            return TEMPORARILY_REJECTED
        if nav_state != self.intended:
            self.intended_before, self.intended = self.intended, nav_state
        self.failsafe = False
        self._run_mode(t_s, nav_state, f"from {source}")
        return ACCEPTED

    def enter(self, t_s: float, nav_state: int, why: str) -> None:
        """A switch PX4 makes by itself (AUTO_TAKEOFF done -> AUTO_LOITER): no availability rule."""
        self.intended_before, self.intended = self.intended, nav_state
        self._run_mode(t_s, nav_state, why)

    def _run_mode(self, t_s: float, nav_state: int, why: str) -> None:
        if nav_state != self.nav_state:
            self.say(t_s, f"mode {MODES[self.nav_state]} -> {MODES[nav_state]} ({why})")
            self.nav_state = nav_state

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
        self.failsafe = False
        self.intended = rules.intent_after_disarm(self.intended, self.intended_before)
        self._run_mode(t_s, self.intended, "disarmed: the intended mode")

    # --- periodic rules ----------------------------------------------------------------------

    def update(self, t_s: float, height_m: float, vel_ned_m_s: tuple[float, float, float],
               thrust_norm: float) -> None:  # fmt: skip
        """Land detection, off-board loss and automatic disarming at time ``t_s``."""
        self._detect_landing(t_s, height_m, vel_ned_m_s, thrust_norm)
        self._offboard_failsafe(t_s)
        if not self.armed or self._landed_since is None:
            return
        landed_for = t_s - self._landed_since
        armed_for = t_s - (self.armed_at_s if self.armed_at_s is not None else t_s)
        if self.took_off and 0 < self.p.COM_DISARM_LAND <= landed_for:
            self._disarm(t_s, "disarmed after landing")
        elif not self.took_off and 0 < self.p.COM_DISARM_PRFLT <= armed_for:
            self._disarm(t_s, f"disarmed: no takeoff within {self.p.COM_DISARM_PRFLT:g} s")

    def _offboard_failsafe(self, t_s: float) -> None:
        """Off-board loss while armed: fail over; back to OFFBOARD once setpoints resume."""
        if not self.armed or self.intended != NAV_OFFBOARD:
            return
        lost = rules.offboard_lost(t_s, self.sp_last_s, self.p.COM_OF_LOSS_T)
        if self.nav_state == NAV_OFFBOARD and lost:
            nav = rules.offboard_loss_failover(self.p.COM_OBL_RC_ACT)
            self.failsafe = True
            self.say(t_s, f"offboard setpoints lost for > {self.p.COM_OF_LOSS_T:g} s: "
                          f"failsafe {NAV_STATE_NAMES.get(nav, nav)}", 4)  # fmt: skip
            self._run_mode(t_s, nav if nav in MODES else NAV_AUTO_LAND, "failsafe")
        elif self.failsafe and self.stream_valid(t_s):
            self.failsafe = False
            self._run_mode(t_s, NAV_OFFBOARD, "setpoints resumed")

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
