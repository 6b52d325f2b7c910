"""Mode switching: ask PX4 for a mode with DO_SET_MODE and confirm it from the heartbeat.

:class:`ModeSwitch` follows PX4's answers: a mode it cannot enter is first ACCEPTED, then
TEMPORARILY_REJECTED; OFFBOARD is refused until PX4 has seen the setpoint stream for a while.
:func:`mode_name` and :func:`mode_name_of` name modes as ULogs do.
"""

from __future__ import annotations

from collections.abc import Callable

from quadtune.mavlink import offboard as ob
from quadtune.offboard.pump import LinkPump

__all__ = ["ModeSwitch", "mode_name", "mode_name_of", "RESEND_S"]

#: DO_SET_MODE is re-sent this often until the heartbeat shows the mode [s].
RESEND_S = 0.5
#: Acks that are not a refusal: MAV_RESULT_ACCEPTED and MAV_RESULT_IN_PROGRESS.
NOT_REFUSED = (0, 5)


class ModeSwitch:
    """Mode requests over the pump's link; ``last_ack`` is the latest request's last ack."""

    def __init__(self, pump: LinkPump) -> None:
        self.pump = pump
        self.last_ack: int | None = None

    def request(
        self,
        main: int,
        sub: int,
        confirm_s: float,
        stream: Callable[[ob.Incoming | None], object] | None = None,
        retry_refused: bool = False,
    ) -> bool:
        """DO_SET_MODE and wait for the heartbeat to show it (re-sent every 0.5 s).

        ``stream(msg)`` is called after every receive, to keep setpoints flowing meanwhile.
        False at once when PX4 acknowledges with a refusal (PX4 first ACCEPTs a mode it cannot
        enter, then sends TEMPORARILY_REJECTED), unless ``retry_refused`` (OFFBOARD, which PX4
        refuses until it has seen the setpoint stream for a while: asked again every 0.5 s), or
        after ``confirm_s`` without the mode.
        """
        pump, link = self.pump, self.pump.link
        want = ob.px4_mode(main, sub)
        pump.acks.pop(ob.CMD_DO_SET_MODE, None)
        self.last_ack = None
        end = link.now() + confirm_s
        while link.now() < end:
            link.send_command(ob.CMD_DO_SET_MODE, ob.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub)
            until = link.now() + RESEND_S
            while link.now() < until:
                msg = pump.pump(0.01)
                if stream is not None:
                    stream(msg)
                if pump.hb is not None and pump.hb.custom_mode == want:
                    return True
                ack = pump.acks.get(ob.CMD_DO_SET_MODE)
                if ack is not None:
                    self.last_ack = ack
                if ack not in (None, *NOT_REFUSED):
                    if not retry_refused:
                        return False
                    pump.acks.pop(ob.CMD_DO_SET_MODE, None)
        return False


def mode_name(hb: ob.VehicleHeartbeat | None) -> str:
    """PX4's name of the heartbeat's mode (OFFBOARD, AUTO_LOITER, ...), as ULogs name it."""
    from quadtune.px4.nav_state import NAV_STATE_NAMES

    if hb is None:
        return "unknown"
    nav = hb.nav_state
    return NAV_STATE_NAMES.get(nav, str(nav)) if nav is not None else f"mode {hb.custom_mode:#x}"


def mode_name_of(main: int, sub: int = 0) -> str:
    """PX4's name of a main/sub mode (AUTO_LOITER, AUTO_LAND, ...)."""
    from quadtune.px4.modes import nav_state_of
    from quadtune.px4.nav_state import NAV_STATE_NAMES

    nav = nav_state_of(main, sub)
    return NAV_STATE_NAMES.get(nav, f"mode {main}/{sub}") if nav is not None else f"{main}/{sub}"
