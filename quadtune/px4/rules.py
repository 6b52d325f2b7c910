"""PX4 commander rules an off-board client meets, as pure functions of the vehicle's situation.

Measured on PX4 SITL (SIH) at a70a5583931d:
- **OFFBOARD** needs a setpoint stream when armed: setpoints at more than 2 Hz (gaps under
  :data:`STREAM_GAP_S`) for :data:`OFFBOARD_WARMUP_S` before the switch.
- **Off-board loss:** no setpoint for ``COM_OF_LOSS_T`` in OFFBOARD is a failsafe to the mode
  ``COM_OBL_RC_ACT`` names (:func:`offboard_loss_failover`; 0, the default, is POSCTL). The
  intended mode stays OFFBOARD, so PX4 re-enters OFFBOARD by itself when setpoints resume.
- **Availability** (:func:`mode_refusal`), checked only when armed (disarmed, PX4 takes any
  mode, OFFBOARD even without a stream): HOLD (AUTO_LOITER) and RTL need a valid global
  position, which run-sih's default EKF2 (height from the range finder) does not have;
  POSCTL, ALTCTL and the manual modes need a manual-control source (RC or MANUAL_CONTROL, as
  ``COM_RC_IN_MODE`` allows); OFFBOARD needs the stream. PX4 answers every DO_SET_MODE with
  two COMMAND_ACKs: ACCEPTED, then the outcome (ACCEPTED, or TEMPORARILY_REJECTED for a mode
  it cannot run now); a SET_MODE message gets one.
- **Manual control** counts under ``COM_RC_IN_MODE`` (:func:`manual_control_present`): 0 RC
  only, 1 MAVLink MANUAL_CONTROL only (PX4 SITL's value), 2 and 3 either, 4 none; a MAVLink
  source is lost after :data:`MANUAL_CONTROL_TIMEOUT_S` without a message.
- **Disarm:** a mode meant for flight only (AUTO_LAND, AUTO_TAKEOFF, AUTO_RTL) reverts to the
  mode intended before it, so after an AUTO_LAND from OFFBOARD ``nav_state`` reads OFFBOARD.
"""

from __future__ import annotations

from dataclasses import dataclass

from quadtune.px4 import nav_state as ns

STREAM_GAP_S = 0.5  # PX4 wants off-board setpoints at more than 2 Hz
MANUAL_CONTROL_TIMEOUT_S = 0.5  # COM_RC_LOSS_T's default
OFFBOARD_WARMUP_S = 1.0  # a stream this long before OFFBOARD is granted
#: COM_OBL_RC_ACT -> the mode an off-board loss fails over to (PX4's parameter enum).
OBL_ACTION_NAV = {
    0: ns.NAV_POSCTL,
    1: ns.NAV_ALTCTL,
    2: ns.NAV_MANUAL,
    3: ns.NAV_AUTO_RTL,
    4: ns.NAV_AUTO_LAND,
    5: ns.NAV_AUTO_LOITER,
}
NEEDS_GLOBAL_POSITION = frozenset({ns.NAV_AUTO_LOITER, ns.NAV_AUTO_RTL, ns.NAV_AUTO_MISSION})
NEEDS_MANUAL_CONTROL = frozenset(
    {ns.NAV_POSCTL, ns.NAV_ALTCTL, ns.NAV_MANUAL, ns.NAV_STAB, ns.NAV_ACRO}
)
FLIGHT_ONLY = frozenset({ns.NAV_AUTO_LAND, ns.NAV_AUTO_TAKEOFF, ns.NAV_AUTO_RTL})


@dataclass(frozen=True)
class Setup:
    """What the vehicle's estimator and inputs provide (what mode availability depends on).

    ``global_position``: False for run-sih's default EKF2 (height from the range finder, no
    global position, as indoors), True for ``run-sih --stock`` (baro height).
    ``manual_control``: an RC or MAVLink MANUAL_CONTROL source is present.
    """

    global_position: bool = False
    manual_control: bool = False


RUN_SIH_DEFAULT = Setup(global_position=False)
RUN_SIH_STOCK = Setup(global_position=True)


def mode_refusal(nav: int, armed: bool, setup: Setup, stream: bool = True) -> str | None:
    """Why PX4 would not switch to ``nav`` now, None if it would (``stream``: a valid
    off-board setpoint stream, see :func:`stream_valid`)."""
    if not armed:
        return None  # PX4: "always allow mode change while disarmed"
    if nav == ns.NAV_OFFBOARD and not stream:
        return "no offboard signal"
    if nav in NEEDS_GLOBAL_POSITION and not setup.global_position:
        return "no valid global position"
    if nav in NEEDS_MANUAL_CONTROL and not setup.manual_control:
        return "no manual control input"
    return None


def manual_control_present(com_rc_in_mode: int, rc: bool, mavlink: bool) -> bool:
    """Whether PX4 has a manual-control source: an RC and/or a fresh MAVLink MANUAL_CONTROL
    stream, as ``COM_RC_IN_MODE`` admits them."""
    if com_rc_in_mode == 0:
        return rc
    if com_rc_in_mode == 1:
        return mavlink
    if com_rc_in_mode in (2, 3):
        return rc or mavlink
    return False


def offboard_loss_failover(com_obl_rc_act: int) -> int:
    """The nav_state an off-board loss fails over to under ``COM_OBL_RC_ACT``.

    PX4's failsafe takes this mode even where a user's switch to it is refused (POSCTL without
    RC holds position with centred sticks), so no availability check applies; an unknown action
    lands.
    """
    return OBL_ACTION_NAV.get(com_obl_rc_act, ns.NAV_AUTO_LAND)


def stream_valid(now_s: float, last_s: float, start_s: float,
                 warmup_s: float = OFFBOARD_WARMUP_S) -> bool:  # fmt: skip
    """A setpoint stream that started at ``start_s``, last seen at ``last_s``, is usable now."""
    return now_s - last_s <= STREAM_GAP_S and last_s - start_s >= warmup_s


def offboard_lost(now_s: float, last_s: float, com_of_loss_t: float) -> bool:
    """In OFFBOARD, no setpoint for longer than COM_OF_LOSS_T."""
    return now_s - last_s > com_of_loss_t


def intent_after_disarm(intended: int, before: int) -> int:
    """The intended mode after disarming: flight-only modes revert to the one before them."""
    return before if intended in FLIGHT_ONLY else intended
