"""PX4 ``vehicle_status.nav_state`` and ``arming_state`` values (``msg/VehicleStatus.msg``)."""

from __future__ import annotations

NAV_MANUAL, NAV_ALTCTL, NAV_POSCTL, NAV_AUTO_MISSION, NAV_AUTO_LOITER = 0, 1, 2, 3, 4
NAV_AUTO_RTL = 5
NAV_ACRO, NAV_DESCEND, NAV_TERMINATION, NAV_OFFBOARD, NAV_STAB = 10, 12, 13, 14, 15
NAV_AUTO_TAKEOFF, NAV_AUTO_LAND = 17, 18

ARMING_STATE_DISARMED, ARMING_STATE_ARMED = 1, 2

#: ``vehicle_status.nav_state`` names (PX4 ``vehicle_status.msg``, NAVIGATION_STATE_*).
NAV_STATE_NAMES: dict[int, str] = {
    0: "MANUAL",
    1: "ALTCTL",
    2: "POSCTL",
    3: "AUTO_MISSION",
    4: "AUTO_LOITER",
    5: "AUTO_RTL",
    6: "POSITION_SLOW",
    7: "FREE5",
    8: "FREE4",
    9: "FREE3",
    10: "ACRO",
    11: "FREE2",
    12: "DESCEND",
    13: "TERMINATION",
    14: "OFFBOARD",
    15: "STAB",
    16: "FREE1",
    17: "AUTO_TAKEOFF",
    18: "AUTO_LAND",
    19: "AUTO_FOLLOW_TARGET",
    20: "AUTO_PRECLAND",
    21: "ORBIT",
    22: "AUTO_VTOL_TAKEOFF",
    23: "EXTERNAL1",
    24: "EXTERNAL2",
    25: "EXTERNAL3",
    26: "EXTERNAL4",
    27: "EXTERNAL5",
    28: "EXTERNAL6",
    29: "EXTERNAL7",
    30: "EXTERNAL8",
}


def nav_state_name(nav: int) -> str:
    """The PX4 name of a nav_state, or ``NAV_<n>`` for one PX4 does not define."""
    return NAV_STATE_NAMES.get(nav, f"NAV_{nav}")
