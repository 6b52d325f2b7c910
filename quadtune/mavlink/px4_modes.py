"""PX4's flight modes on MAVLink: custom_mode = (main << 16) | (sub << 24), and nav_state.

PX4 reports its mode in HEARTBEAT ``custom_mode`` and takes one in DO_SET_MODE
(param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, param2 = main, param3 = sub). Internally the same
mode is a ``vehicle_status.nav_state``; :data:`NAV_STATE_BY_MODE` maps between the two for the
modes an off-board client meets.
"""

from __future__ import annotations

MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO, MAIN_ACRO, MAIN_OFFBOARD, MAIN_STAB = (
    1, 2, 3, 4, 5, 6, 7,
)  # fmt: skip
SUB_TAKEOFF, SUB_LOITER, SUB_MISSION, SUB_RTL, SUB_LAND = 2, 3, 4, 5, 6

#: (main, sub) -> PX4 nav_state (vehicle_status.msg NAVIGATION_STATE_*).
NAV_STATE_BY_MODE: dict[tuple[int, int], int] = {
    (MAIN_MANUAL, 0): 0,
    (MAIN_ALTCTL, 0): 1,
    (MAIN_POSCTL, 0): 2,
    (MAIN_AUTO, SUB_MISSION): 3,
    (MAIN_AUTO, SUB_LOITER): 4,
    (MAIN_AUTO, SUB_RTL): 5,
    (MAIN_ACRO, 0): 10,
    (MAIN_OFFBOARD, 0): 14,
    (MAIN_STAB, 0): 15,
    (MAIN_AUTO, SUB_TAKEOFF): 17,
    (MAIN_AUTO, SUB_LAND): 18,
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
