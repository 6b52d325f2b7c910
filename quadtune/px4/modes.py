"""PX4's flight modes on MAVLink: custom_mode = (main << 16) | (sub << 24), and nav_state.

PX4 reports its mode in HEARTBEAT ``custom_mode`` and takes one in DO_SET_MODE
(param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, param2 = main, param3 = sub). Internally the same
mode is a ``vehicle_status.nav_state``; :data:`NAV_STATE_BY_MODE` maps between the two for the
modes an off-board client meets. The main and sub numbers are pymavlink's
(``mavutil.PX4_CUSTOM_MAIN_MODE_*``, ``PX4_CUSTOM_SUB_MODE_*``).
"""

from __future__ import annotations

from pymavlink import mavutil

from quadtune.px4 import nav_state as ns

MAIN_MANUAL = mavutil.PX4_CUSTOM_MAIN_MODE_MANUAL
MAIN_ALTCTL = mavutil.PX4_CUSTOM_MAIN_MODE_ALTCTL
MAIN_POSCTL = mavutil.PX4_CUSTOM_MAIN_MODE_POSCTL
MAIN_AUTO = mavutil.PX4_CUSTOM_MAIN_MODE_AUTO
MAIN_ACRO = mavutil.PX4_CUSTOM_MAIN_MODE_ACRO
MAIN_OFFBOARD = mavutil.PX4_CUSTOM_MAIN_MODE_OFFBOARD
MAIN_STAB = mavutil.PX4_CUSTOM_MAIN_MODE_STABILIZED
SUB_TAKEOFF = mavutil.PX4_CUSTOM_SUB_MODE_AUTO_TAKEOFF
SUB_LOITER = mavutil.PX4_CUSTOM_SUB_MODE_AUTO_LOITER
SUB_MISSION = mavutil.PX4_CUSTOM_SUB_MODE_AUTO_MISSION
SUB_RTL = mavutil.PX4_CUSTOM_SUB_MODE_AUTO_RTL
SUB_LAND = mavutil.PX4_CUSTOM_SUB_MODE_AUTO_LAND

#: (main, sub) -> PX4 nav_state (vehicle_status.msg NAVIGATION_STATE_*).
NAV_STATE_BY_MODE: dict[tuple[int, int], int] = {
    (MAIN_MANUAL, 0): ns.NAV_MANUAL,
    (MAIN_ALTCTL, 0): ns.NAV_ALTCTL,
    (MAIN_POSCTL, 0): ns.NAV_POSCTL,
    (MAIN_AUTO, SUB_MISSION): ns.NAV_AUTO_MISSION,
    (MAIN_AUTO, SUB_LOITER): ns.NAV_AUTO_LOITER,
    (MAIN_AUTO, SUB_RTL): ns.NAV_AUTO_RTL,
    (MAIN_ACRO, 0): ns.NAV_ACRO,
    (MAIN_OFFBOARD, 0): ns.NAV_OFFBOARD,
    (MAIN_STAB, 0): ns.NAV_STAB,
    (MAIN_AUTO, SUB_TAKEOFF): ns.NAV_AUTO_TAKEOFF,
    (MAIN_AUTO, SUB_LAND): ns.NAV_AUTO_LAND,
}
MODE_BY_NAV_STATE = {v: k for k, v in NAV_STATE_BY_MODE.items()}


def custom_mode(main: int, sub: int = 0) -> int:
    """HEARTBEAT/SET_MODE custom_mode of a PX4 main/sub mode."""
    return (main << 16) | (sub << 24)


def split_custom_mode(mode: int) -> tuple[int, int]:
    """(main, sub) of a custom_mode."""
    return (mode >> 16) & 0xFF, (mode >> 24) & 0xFF


def nav_state_of(main: int, sub: int) -> int | None:
    """The nav_state of a main/sub pair; sub is ignored outside AUTO. None if unknown."""
    return NAV_STATE_BY_MODE.get((main, sub if main == MAIN_AUTO else 0))


def custom_mode_of(nav_state: int) -> int:
    """The custom_mode PX4 reports for a nav_state (0 if it has none here)."""
    main_sub = MODE_BY_NAV_STATE.get(nav_state)
    return custom_mode(*main_sub) if main_sub else 0
