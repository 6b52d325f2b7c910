"""PX4's parameters read over the link: hover thrust, the inner-loop lag, simulator or not.

Each read is a PARAM_REQUEST_READ, re-sent every 0.25 s, answered through the
:class:`~quadtune.offboard.pump.LinkPump`'s parameter values.
"""

from __future__ import annotations

from quadtune.core.errors import VehicleStateError
from quadtune.core.params import Scenario
from quadtune.mavlink.params import decode
from quadtune.offboard.pump import LinkPump

__all__ = ["read_param", "hover_thrust", "inner_lag", "simulator"]

#: A PARAM_REQUEST_READ is re-sent this often while unanswered [s].
RESEND_S = 0.25
#: The lag assumed when neither MC_ROLL_P nor MC_PITCH_P can be read [s].
DEFAULT_LAG_S = 0.25


def read_param(pump: LinkPump, name: str, timeout_s: float = 2.0) -> float | None:
    """A vehicle parameter by PARAM_REQUEST_READ (re-sent every 0.25 s), None if unanswered."""
    pump.params.pop(name, None)
    link = pump.link
    end = link.now() + timeout_s
    while link.now() < end:
        link.request_param(name)
        if pump.wait(min(RESEND_S, end - link.now()), lambda: name in pump.params):
            pv = pump.params[name]
            return float(decode(pv.raw, pv.param_type))
    return None


def hover_thrust(pump: LinkPump, scenario: Scenario) -> tuple[float, str]:
    """``trim.hover_thrust`` of the config, else the vehicle's MPC_THR_HOVER, and its source."""
    if scenario.trim.hover_thrust is not None:
        return scenario.trim.hover_thrust, "config trim.hover_thrust"
    value = read_param(pump, "MPC_THR_HOVER")
    if value is None or not 0.0 < value < 1.0:
        raise VehicleStateError(
            "MPC_THR_HOVER: no usable value from the vehicle "
            f"(got {value!r}); set trim.hover_thrust in the config"
        )
    return value, "vehicle MPC_THR_HOVER"


def inner_lag(pump: LinkPump, scenario: Scenario) -> tuple[float, str]:
    """The prediction horizon: ``offboard.lag_s``, else 1 / MC_ROLL_P of the vehicle."""
    from quadtune.core.offboard import lag_from_roll_gain

    if scenario.offboard.lag_s is not None:
        return scenario.offboard.lag_s, "config offboard.lag_s"
    roll, pitch = read_param(pump, "MC_ROLL_P", 1.0), read_param(pump, "MC_PITCH_P", 1.0)
    lag = lag_from_roll_gain(roll, pitch)
    if lag is None:
        return DEFAULT_LAG_S, "default 0.25 s (MC_ROLL_P/MC_PITCH_P unreadable)"
    return lag, f"1 / mean(MC_ROLL_P={_show(roll)}, MC_PITCH_P={_show(pitch)})"


def simulator(pump: LinkPump) -> tuple[bool, str]:
    """A simulator has SYS_HITL >= 1 (HITL, SIH) or SENS_EN_GPSSIM = 1 (PX4 SITL)."""
    hitl = read_param(pump, "SYS_HITL", 1.0)
    if hitl is not None and hitl >= 1:
        return True, f"SYS_HITL={_show(hitl)}"
    gpssim = read_param(pump, "SENS_EN_GPSSIM", 1.0)
    found = f"SYS_HITL={_show(hitl)}, SENS_EN_GPSSIM={_show(gpssim)}"
    return bool((gpssim or 0) >= 1), found


def _show(v: float | None) -> str:
    return "none" if v is None else f"{v:g}"
