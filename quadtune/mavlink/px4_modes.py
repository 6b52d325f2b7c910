"""PX4's flight modes on MAVLink: moved to :mod:`quadtune.px4.modes` (re-exported here)."""

from __future__ import annotations

from quadtune.px4.modes import (
    MAIN_ACRO,
    MAIN_ALTCTL,
    MAIN_AUTO,
    MAIN_MANUAL,
    MAIN_OFFBOARD,
    MAIN_POSCTL,
    MAIN_STAB,
    MODE_BY_NAV_STATE,
    NAV_STATE_BY_MODE,
    SUB_LAND,
    SUB_LOITER,
    SUB_MISSION,
    SUB_RTL,
    SUB_TAKEOFF,
    custom_mode,
    custom_mode_of,
    nav_state_of,
    split_custom_mode,
)

__all__ = [
    "MAIN_ACRO", "MAIN_ALTCTL", "MAIN_AUTO", "MAIN_MANUAL", "MAIN_OFFBOARD", "MAIN_POSCTL",
    "MAIN_STAB", "MODE_BY_NAV_STATE", "NAV_STATE_BY_MODE", "SUB_LAND", "SUB_LOITER",
    "SUB_MISSION", "SUB_RTL", "SUB_TAKEOFF", "custom_mode", "custom_mode_of", "nav_state_of",
    "split_custom_mode",
]  # fmt: skip
