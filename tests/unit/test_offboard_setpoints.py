"""The setpoint sender alone: one setpoint per position sample, the stock-PX4 baseline's
position setpoints, the resend that keeps 50 Hz, and silence after a stop."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from helpers.fake_px4 import FakeOffboardLink, FakePX4

from quadtune.config import load_config
from quadtune.core.offboard import OffboardLaw
from quadtune.core.trajectory import build_curve
from quadtune.mavlink import offboard as ob
from quadtune.offboard.setpoints import MIN_SETPOINT_RATE_HZ, SetpointSender
from quadtune.ulog.fly_log import FlightRecord

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "thesis_circle.yaml"
SAMPLE = ob.LocalPosition(1000, (-0.65, 0.2, -0.85), (0.0, 0.0, 0.0))


def _sender(baseline: str = "law") -> tuple[SetpointSender, FakeOffboardLink]:
    s = load_config(CONFIG)
    p0 = s.initial.pos_ned_m
    curve = build_curve(s.trajectory, (p0[0], p0[1]))
    link = FakeOffboardLink(FakePX4())
    sender = SetpointSender(link, FlightRecord(link.now(), 0.0), curve, baseline)  # type: ignore[arg-type]
    sender.law = OffboardLaw(s, curve, 0.5)
    sender.law.engage(0.0)
    return sender, link


def _sent(link: FakeOffboardLink) -> list[str]:
    return [what for _t, what in link.sent]


def test_a_sample_gives_one_attitude_setpoint_timed_and_recorded() -> None:
    sender, link = _sender()
    sender.step(SAMPLE, engaged=True)
    assert _sent(link) == ["attitude"] and sender.sent == 1
    assert sender.last_cmd is not None and sender.last_pos_sp is None
    assert len(sender.latencies) == 1 and len(sender.rec.law) == 1
    assert sender.rec.law[0][-1] == 1.0  # engaged


def test_the_baseline_sends_a_position_setpoint_on_the_curve_at_z_ref() -> None:
    sender, link = _sender("px4-position")
    sender.step(SAMPLE, engaged=False)
    assert _sent(link) == ["position"]
    (x, y, z), vel, _yaw = sender.last_pos_sp
    s = load_config(CONFIG)
    assert z == pytest.approx(-s.movement.z_ref_m, abs=1e-9)
    assert vel[2] == 0.0
    np.testing.assert_allclose(sender.curve.project(np.array([[x, y]])), [[x, y]], atol=1e-6)


def test_the_last_setpoint_is_resent_when_due_and_never_after_a_stop() -> None:
    sender, link = _sender()
    sender.resend_if_due()
    assert _sent(link) == []  # nothing to resend yet
    sender.step(SAMPLE, engaged=True)
    sender.resend_if_due()
    assert _sent(link) == ["attitude"]  # not due yet
    link.vehicle.t += 1.0 / MIN_SETPOINT_RATE_HZ
    assert sender.due()
    sender.resend_if_due()
    assert _sent(link) == ["attitude", "attitude"] and sender.sent == 2
    sender.stopped = True
    link.vehicle.t += 1.0
    sender.resend_if_due()
    sender.send(None, ((0.0, 0.0, -1.0), None, 0.0))
    assert sender.sent == 2 and len(_sent(link)) == 2
