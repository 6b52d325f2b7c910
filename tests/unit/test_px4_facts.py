"""PX4's facts have one home (quadtune.px4) and the stand-in's parameters agree with it."""

from __future__ import annotations

import dataclasses

import pytest

from quadtune.core.params import Px4
from quadtune.mavlink import parammap
from quadtune.mavlink.params import REAL32
from quadtune.px4 import modes, nav_state, param_meta, rules, sih
from quadtune.ulog import px4_msgs


def test_old_import_names_are_the_new_ones():
    assert px4_msgs.NAV_STATE_NAMES is nav_state.NAV_STATE_NAMES
    assert px4_msgs.ARMING_STATE_ARMED == nav_state.ARMING_STATE_ARMED


def test_mode_numbers_are_pymavlinks():
    from pymavlink import mavutil

    _flags, main, sub = mavutil.px4_map["LOITER"]
    assert modes.nav_state_of(main, sub) == nav_state.NAV_AUTO_LOITER
    _flags, main, sub = mavutil.px4_map["OFFBOARD"]
    assert modes.custom_mode_of(nav_state.NAV_OFFBOARD) == modes.custom_mode(main, sub)


def test_the_stand_ins_parameters_are_px4_sitl_sihs():
    p = Px4()
    for f in dataclasses.fields(p):
        m = param_meta.meta(f.name)
        value = getattr(p, f.name)
        assert m is not None, f"{f.name} is not a parameter of {param_meta.px4_version()}"
        assert m.param_type == ("INT32" if isinstance(value, int) else "REAL32"), f.name
        assert value == sih.SIH_OVERRIDES.get(f.name, m.default), f.name
        lo, hi = param_meta.px4_range(f.name) or (-float("inf"), float("inf"))
        assert lo <= value <= hi, f.name
    for name, value in sih.SIH_MEASURED.items():
        assert getattr(p, name) == value, name


def test_upload_range_checks_use_px4s_metadata_and_name_the_version():
    with pytest.raises(Exception, match=r"outside PX4's published range 0\.\.12 .*a70a5583931d"):
        parammap.check_plan([parammap.Planned("MC_ROLL_P", 20.0, REAL32, "x")])
    parammap.check_plan([parammap.Planned("MC_ROLL_P", 6.5, REAL32, "x")])  # in range
    assert param_meta.px4_range("TRJ_K_F") is None  # not PX4's: the map's range applies


def test_mode_rules():
    d, s = rules.RUN_SIH_DEFAULT, rules.RUN_SIH_STOCK
    assert rules.mode_refusal(nav_state.NAV_AUTO_LOITER, armed=True, setup=d)
    assert rules.mode_refusal(nav_state.NAV_AUTO_LOITER, armed=True, setup=s) is None
    assert rules.mode_refusal(nav_state.NAV_POSCTL, armed=True, setup=s)
    assert rules.mode_refusal(nav_state.NAV_POSCTL, armed=False, setup=d) is None
    assert rules.mode_refusal(nav_state.NAV_AUTO_LAND, armed=True, setup=d) is None
    assert rules.mode_refusal(nav_state.NAV_OFFBOARD, armed=True, setup=d, stream=False)
    assert rules.mode_refusal(nav_state.NAV_OFFBOARD, armed=False, setup=d, stream=False) is None
    assert rules.offboard_loss_failover(0) == nav_state.NAV_POSCTL
    assert rules.intent_after_disarm(nav_state.NAV_AUTO_LAND, nav_state.NAV_OFFBOARD) == (
        nav_state.NAV_OFFBOARD
    )
