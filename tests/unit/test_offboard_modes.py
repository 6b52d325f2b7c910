"""Mode switching alone, on the in-memory PX4 with PX4's mode rules: granted and confirmed
from the heartbeat, refused at once, OFFBOARD asked again while setpoints stream."""

from __future__ import annotations

import pytest
from helpers.fake_px4 import FakeOffboardLink, FakePX4

from quadtune.mavlink import offboard as ob
from quadtune.offboard.modes import ModeSwitch, mode_name, mode_name_of
from quadtune.offboard.pump import LinkPump
from quadtune.ulog.fly_log import FlightRecord

AIRBORNE = dict(pos=(-0.65, 0.2, -0.85), armed=True)


def _switch(vehicle: FakePX4) -> ModeSwitch:
    link = FakeOffboardLink(vehicle)
    pump = LinkPump(link, FlightRecord(link.now(), 0.0), "local_position_ned")
    pump.wait(1.1, lambda: pump.hb is not None)
    return ModeSwitch(pump)


def test_a_mode_granted_is_confirmed_from_the_heartbeat() -> None:
    sw = _switch(FakePX4(**AIRBORNE))  # type: ignore[arg-type]
    assert sw.request(ob.PX4_MAIN_AUTO, ob.PX4_SUB_LOITER, confirm_s=2.0)
    assert mode_name(sw.pump.hb) == "AUTO_LOITER" and sw.last_ack == ob.MAV_RESULT_ACCEPTED


def test_a_refusal_returns_at_once_with_its_ack() -> None:
    sw = _switch(FakePX4(**AIRBORNE))  # type: ignore[arg-type]
    t0 = sw.pump.link.now()
    assert not sw.request(ob.PX4_MAIN_OFFBOARD, 0, confirm_s=2.0)  # no setpoint stream
    assert sw.last_ack == 1  # TEMPORARILY_REJECTED
    assert sw.pump.link.now() - t0 < 0.5
    assert mode_name(sw.pump.hb) == "POSCTL"


def test_offboard_is_asked_again_while_setpoints_stream_until_px4_grants_it() -> None:
    v = FakePX4(**AIRBORNE)  # type: ignore[arg-type]
    sw = _switch(v)
    link = sw.pump.link

    def stream(_msg: ob.Incoming | None) -> None:
        link.send_position_target(v.pos, None, 0.0)

    assert sw.request(ob.PX4_MAIN_OFFBOARD, 0, confirm_s=3.0, stream=stream, retry_refused=True)
    asks = [what for _t, what in link.sent if what == f"command {ob.CMD_DO_SET_MODE}"]
    assert len(asks) >= 2 and mode_name(sw.pump.hb) == "OFFBOARD"


def test_no_mode_within_the_confirm_time_is_false() -> None:
    v = FakePX4(**AIRBORNE, heartbeat_settable=False)  # type: ignore[arg-type]
    sw = _switch(v)
    v.on_command = lambda command, params: None  # type: ignore[method-assign]
    t0 = sw.pump.link.now()
    assert not sw.request(ob.PX4_MAIN_AUTO, ob.PX4_SUB_LOITER, confirm_s=1.0)
    assert sw.pump.link.now() - t0 == pytest.approx(1.0, abs=0.02) and sw.last_ack is None


def test_modes_are_named_as_ulogs_name_them() -> None:
    assert mode_name(None) == "unknown"
    assert mode_name_of(ob.PX4_MAIN_AUTO, ob.PX4_SUB_LAND) == "AUTO_LAND"
    assert mode_name_of(ob.PX4_MAIN_OFFBOARD) == "OFFBOARD"
