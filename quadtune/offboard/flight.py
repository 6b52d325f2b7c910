"""One ``fly`` run: the link pump, the vehicle's parameters, the live parameters, the setpoint
sender and mode switching, joined on one link.

:class:`Flight` owns the link and what the phases of :mod:`quadtune.commands.fly` share: the
scenario (live parameter changes apply to it and to the law at once), the curve and the fence,
fly's flight record and its events.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

from quadtune.core.errors import LinkTimeout
from quadtune.core.offboard import Fence, OffboardLaw
from quadtune.core.params import Scenario
from quadtune.mavlink import offboard as ob
from quadtune.offboard.modes import ModeSwitch, mode_name
from quadtune.offboard.param_service import ParamService
from quadtune.offboard.pump import LinkPump
from quadtune.offboard.setpoints import Baseline, SetpointSender
from quadtune.ulog.fly_log import FlightRecord

__all__ = ["OnStop", "FlyOptions", "Flight"]

OnStop = Literal["hold", "land", "none"]
#: Streams asked of the vehicle besides the position source (message id, rate in Hz).
FIXED_STREAMS_HZ = ((ob.MSG_EXTENDED_SYS_STATE, 5.0), (ob.MSG_ESTIMATOR_STATUS, 5.0))


@dataclass(frozen=True)
class FlyOptions:
    """Switches of ``quadtune fly`` (times in s, heights in m above the local origin)."""

    takeoff_m: float | None = None
    duration_s: float | None = None
    wait_for_pilot: bool = False
    i_know_real: bool = False
    land: bool = False
    on_stop: OnStop = "hold"
    baseline: Baseline = "law"
    ulog_path: Path | None = None
    connect_timeout_s: float = 10.0
    map_path: Path | None = None
    serve_url: str | None = None  # a second link for parameter clients


class Flight:
    """One ``fly`` run on an :class:`~quadtune.mavlink.offboard.OffboardLink`."""

    def __init__(
        self,
        scenario: Scenario,
        link: ob.OffboardLink,
        opts: FlyOptions,
        url: str = "",
        on_event: Callable[[str, int], None] | None = None,
        stop_flag: dict[str, str] | None = None,
    ) -> None:
        from quadtune.core.trajectory import build_curve

        self.s = scenario
        self.link = link
        self.opts = opts
        self.url = url
        self.on_event = on_event or (lambda _m, _level: None)
        self.flag = stop_flag if stop_flag is not None else {}
        self.curve = build_curve(scenario.trajectory, scenario.initial.pos_ned_m[:2])
        self.fence = Fence.from_scenario(scenario)
        self.t0 = link.now()
        self.rec = FlightRecord(self.t0, time.time())
        self.vehicle = LinkPump(link, self.rec, scenario.offboard.position_source, self.flag)
        self.params = ParamService(self.t, self.event)
        self.setpoints = SetpointSender(link, self.rec, self.curve, opts.baseline)
        self.modes = ModeSwitch(self.vehicle)
        self.vehicle.on_receive.append(self._apply_param_changes)
        self.events: list[tuple[float, str]] = []
        self.took_off = False  # True once our own --takeoff left the vehicle in OFFBOARD
        self.engaged_at: float | None = None
        self.engaged_sent = 0
        self.engaged_pos = 0
        self.lag_source = "not read"

    @property
    def law(self) -> OffboardLaw | None:
        return self.setpoints.law

    @law.setter
    def law(self, law: OffboardLaw | None) -> None:
        self.setpoints.law = law

    def t(self) -> float:
        """Seconds since the flight started, on the link's clock."""
        return self.link.now() - self.t0

    def event(self, text: str, level: int = 6) -> None:
        t = self.t()
        self.events.append((round(t, 4), text))
        self.rec.log(self.link.now(), text, level)
        self.on_event(f"{t:8.3f} s  {text}", level)

    def connect(self) -> None:
        """Wait for the autopilot's heartbeat, aim at it and ask for the streams fly needs."""
        v = self.vehicle
        if not v.wait(self.opts.connect_timeout_s, lambda: v.hb is not None):
            raise LinkTimeout(
                f"{self.url or 'the link'}: no autopilot HEARTBEAT within "
                f"{self.opts.connect_timeout_s:g} s"
            )
        assert v.hb is not None
        self.link.set_target(v.hb.system, v.hb.component)
        o = self.s.offboard
        position_msg = (
            ob.MSG_ODOMETRY if o.position_source == "odometry" else ob.MSG_LOCAL_POSITION_NED
        )
        for msg_id, hz in (
            (position_msg, o.position_rate_hz),
            (ob.MSG_ATTITUDE_QUATERNION, o.attitude_rate_hz),
            (ob.MSG_HEARTBEAT, o.heartbeat_rate_hz),
            (ob.MSG_CURRENT_MODE, o.heartbeat_rate_hz),
            *FIXED_STREAMS_HZ,
        ):
            self.link.send_command(ob.CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)
        self.event(f"connected to system {v.hb.system}, mode {mode_name(v.hb)}")

    def serve_params(self, hover: float) -> None:
        """Serve the TRJ_* parameters (with the hover thrust in use) on the link, and on
        ``serve_url`` too when given."""
        s = replace(self.s, trim=replace(self.s.trim, hover_thrust=hover))
        self.s = s
        hb = self.vehicle.hb
        assert hb is not None
        served = self.params.serve(s, hb.system, self.opts.map_path)
        self.rec.parameters.update(served)
        self.link.serve_params(self.params.server)
        if self.opts.serve_url is not None:
            from quadtune.mavlink.offboard import MavutilParamLink

            self.vehicle.param_link = MavutilParamLink(
                self.opts.serve_url, hb.system, self.params.server
            )

    def _apply_param_changes(self) -> None:
        if self.params.pending:
            self.s = self.params.apply(self.s, self.law)

    def step(self, engaged: bool) -> None:
        """Compute and send the setpoint for the latest position sample."""
        assert self.vehicle.pos is not None
        self.setpoints.step(self.vehicle.pos, engaged)

    def mark_engaged(self) -> None:
        """The law flies from now on; the estimator's flags are strict from here."""
        self.engaged_at = self.link.now()
        self.vehicle.engaged = True

    def set_mode(
        self,
        main: int,
        sub: int = 0,
        stream: Callable[[ob.Incoming | None], object] | None = None,
        confirm_s: float | None = None,
        retry_refused: bool = False,
    ) -> bool:
        """:meth:`ModeSwitch.request`, within ``offboard.mode_confirm_s`` unless ``confirm_s``."""
        if confirm_s is None:
            confirm_s = self.s.offboard.mode_confirm_s
        return self.modes.request(main, sub, confirm_s, stream, retry_refused)
