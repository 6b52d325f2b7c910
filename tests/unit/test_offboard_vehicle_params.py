"""PX4's parameters read through the link pump alone, on the in-memory PX4."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from helpers.fake_px4 import FakeOffboardLink, FakePX4

from quadtune.config import load_config
from quadtune.core.errors import VehicleStateError
from quadtune.mavlink.params import INT32, REAL32
from quadtune.offboard import vehicle_params as vp
from quadtune.offboard.pump import LinkPump
from quadtune.ulog.fly_log import FlightRecord

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "thesis_circle.yaml"


def _pump(vehicle: FakePX4) -> LinkPump:
    link = FakeOffboardLink(vehicle)
    return LinkPump(link, FlightRecord(link.now(), 0.0), "local_position_ned")


def test_a_parameter_is_read_and_an_unknown_one_is_none_after_its_timeout() -> None:
    p = _pump(FakePX4())
    assert vp.read_param(p, "MPC_THR_HOVER") == pytest.approx(0.5)
    t0 = p.link.now()
    assert vp.read_param(p, "NO_SUCH_PARAM", timeout_s=0.6) is None
    asks = [what for t, what in p.link.sent if t >= t0 and what == "param NO_SUCH_PARAM"]
    assert p.link.now() - t0 == pytest.approx(0.6, abs=0.01) and len(asks) == 3


def test_hover_thrust_from_the_config_first_then_the_vehicle_and_never_an_unusable_one() -> None:
    s = load_config(CONFIG)
    assert vp.hover_thrust(_pump(FakePX4()), s) == (pytest.approx(0.5), "vehicle MPC_THR_HOVER")
    own = replace(s, trim=replace(s.trim, hover_thrust=0.42))
    assert vp.hover_thrust(_pump(FakePX4()), own) == (0.42, "config trim.hover_thrust")
    with pytest.raises(VehicleStateError, match="MPC_THR_HOVER: no usable value"):
        vp.hover_thrust(_pump(FakePX4(params={"MPC_THR_HOVER": (REAL32, 0.0)})), s)


def test_the_lag_is_one_over_the_roll_gain_or_the_default() -> None:
    s = load_config(CONFIG)
    lag, source = vp.inner_lag(_pump(FakePX4()), s)
    assert lag == pytest.approx(0.25) and source.startswith("1 / mean(MC_ROLL_P=4")
    lag, source = vp.inner_lag(_pump(FakePX4(params={})), s)
    assert lag == vp.DEFAULT_LAG_S and "unreadable" in source


def test_a_simulator_shows_in_sys_hitl_or_sens_en_gpssim() -> None:
    assert vp.simulator(_pump(FakePX4())) == (True, "SYS_HITL=0, SENS_EN_GPSSIM=1")
    sih = FakePX4(params={"SYS_HITL": (INT32, 2)})
    assert vp.simulator(_pump(sih)) == (True, "SYS_HITL=2")
    real = FakePX4(params={"SYS_HITL": (INT32, 0), "SENS_EN_GPSSIM": (INT32, 0)})
    assert vp.simulator(_pump(real)) == (False, "SYS_HITL=0, SENS_EN_GPSSIM=0")
