"""The link pump alone, on the in-memory PX4: the vehicle's state from its stream, our own
heartbeat, the configured position source, the estimator's flags and a stop by signal."""

from __future__ import annotations

import pytest
from helpers.fake_px4 import FakeOffboardLink, FakePX4

from quadtune.mavlink import offboard as ob
from quadtune.offboard.pump import LinkPump
from quadtune.offboard.stop import FlightStop
from quadtune.ulog.fly_log import FlightRecord


def _pump(
    vehicle: FakePX4, source: str = "local_position_ned", flag: dict[str, str] | None = None
) -> tuple[LinkPump, FakeOffboardLink]:
    link = FakeOffboardLink(vehicle)
    return LinkPump(link, FlightRecord(link.now(), 0.0), source, flag), link


def test_the_stream_fills_in_heartbeat_position_attitude_and_landed_state() -> None:
    p, _ = _pump(FakePX4(pos=(1.0, 2.0, -3.0), armed=True))
    assert p.wait(1.5, lambda: None not in (p.hb, p.pos, p.att, p.landed))
    assert p.hb is not None and p.armed and p.hb.main_mode == ob.PX4_MAIN_POSCTL
    assert p.pos is not None and p.pos.pos_ned_m == pytest.approx((1.0, 2.0, -3.0), abs=0.05)
    assert p.landed is False and p.pos_count >= 1
    assert p.rec.status[0][2] == 1  # armed, recorded once
    assert p.rec.landed == [(p.rec.landed[0][0], 0)] and p.rec.attitude


def test_our_heartbeat_goes_out_once_a_second() -> None:
    p, link = _pump(FakePX4())
    p.wait(2.5)
    beats = [t for t, what in link.sent if what == "heartbeat"]
    assert len(beats) == 3 and beats[1] - beats[0] == pytest.approx(1.0, abs=0.03)


def test_only_the_configured_position_source_counts() -> None:
    p, _ = _pump(FakePX4(), source="odometry")
    p.wait(0.5)
    assert p.pos is not None and p.pos.source == "odometry"
    local, _ = _pump(FakePX4())
    local.wait(0.5)
    assert local.pos is not None and local.pos.source == "local_position_ned"


def test_a_bad_estimator_status_is_forgiven_on_the_ground_and_counts_once_engaged() -> None:
    v = FakePX4(estimate_bad_at_s=0.5)
    p, _ = _pump(v)
    p.wait(1.0)
    assert not p.estimate_ok and "ESTIMATOR_STATUS flags" in p.estimate_detail
    v.estimate_bad_at_s = None
    p.wait(0.5)
    assert p.estimate_ok  # the latest status decides before engagement
    p.engaged = True
    v.estimate_bad_at_s = v.t
    assert p.wait(0.5, lambda: not p.estimate_ok)
    p.wait(0.5)  # more bad samples while engaged: still bad
    assert not p.estimate_ok
    v.estimate_bad_at_s = None
    p.wait(0.5)  # and a good one afterwards forgives nothing while engaged
    assert not p.estimate_ok


def test_acks_and_parameter_values_are_kept_and_hooks_run_after_each_message() -> None:
    p, link = _pump(FakePX4())
    seen: list[int] = []
    p.on_receive.append(lambda: seen.append(1))
    link.send_command(ob.CMD_COMPONENT_ARM_DISARM, 1.0)
    link.request_param("MPC_THR_HOVER")
    assert p.wait(0.5, lambda: "MPC_THR_HOVER" in p.params)
    assert p.acks[ob.CMD_COMPONENT_ARM_DISARM] == ob.MAV_RESULT_ACCEPTED and seen


def test_a_signal_stops_the_wait() -> None:
    flag: dict[str, str] = {}
    p, _ = _pump(FakePX4(), flag=flag)
    flag["signal"] = "SIGINT"
    with pytest.raises(FlightStop) as stop:
        p.wait(1.0)
    assert stop.value.reason == "interrupted" and "SIGINT" in stop.value.detail
