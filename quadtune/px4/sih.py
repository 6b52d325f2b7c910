"""PX4 SITL with its SIH quadrotor (``run-sih``, airframe 10040): where it differs from the
parameter metadata's defaults (:mod:`.param_meta`), as the running vehicle reports them.

The stand-in's ``sitl.px4`` defaults (:class:`quadtune.core.params.Px4`) are the metadata's
defaults with these applied; a unit test holds them to it.
"""

from __future__ import annotations

#: Values PX4 SITL SIH reports that are not the metadata's default (measured 2026-12-18).
SIH_OVERRIDES: dict[str, float | int] = {
    "COM_RC_IN_MODE": 1,  # the SITL startup: MAVLink joystick only (PX4's default is 3)
    "SENS_EN_GPSSIM": 1,  # SIH's simulated GPS
}
#: Values measured on the running vehicle that equal the metadata's default (for the record).
SIH_MEASURED: dict[str, float | int] = {
    "SYS_HITL": 0,
    "MC_ROLL_P": 4.0,
    "MC_PITCH_P": 4.0,
    "MPC_THR_HOVER": 0.5,
    "COM_OF_LOSS_T": 1.0,
    "COM_OBL_RC_ACT": 0,
}
