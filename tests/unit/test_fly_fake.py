"""The ``fly`` state machine against the in-memory PX4 (virtual clock, PX4's mode rules).

Every stop reason, the engagement rules, the takeover-notice latency, live parameters and the
flight's own ULog. Virtual time makes each flight take well under a second of wall time.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers.fake_px4 import FakeOffboardLink, FakePX4

from quadtune.commands.fly import run_flight
from quadtune.config import load_config
from quadtune.core.errors import FLY_EXIT_CODES, VehicleStateError
from quadtune.mavlink import offboard as ob
from quadtune.mavlink.param_server import SetRequest
from quadtune.mavlink.params import INT32, REAL32, encode
from quadtune.offboard.flight import Flight, FlyOptions

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "thesis_circle.yaml"
AIRBORNE = dict(pos=(-0.65, 0.2, -0.85), armed=True)


def _fly(vehicle: FakePX4, *, overrides=(), flag=None, setup=None, **opts):  # type: ignore[no-untyped-def]
    s = load_config(CONFIG, overrides=tuple(overrides))
    link = FakeOffboardLink(vehicle)
    if setup is not None:
        setup(link)
    fl = Flight(s, link, FlyOptions(**opts), "fake", stop_flag=flag)
    return run_flight(fl), fl, link


def _setpoints_after(vehicle: FakePX4, t_s: float) -> list[tuple[float, str, int]]:
    return [r for r in vehicle.received if r[0] > t_s and r[1] in ("attitude", "position")]


def test_takeoff_fly_land_on_the_fake_tracks_the_circle_and_writes_an_analysable_ulog(
    tmp_path: Path,
) -> None:
    from typer.testing import CliRunner

    from quadtune.cli import app
    from quadtune.config import scenario_to_yaml
    from quadtune.ulog.fly_log import write_fly_ulog

    v = FakePX4()
    res, fl, _ = _fly(v, takeoff_m=0.85, duration_s=25.0, land=True)
    assert res.stop_reason == "duration" and res.exit_code == 0
    assert res.engaged_s == pytest.approx(25.0, abs=0.02)
    assert res.landed is True and not v.armed
    assert res.setpoint_rate_hz is not None and res.setpoint_rate_hz >= 50.0
    assert res.hover_thrust == 0.5 and res.hover_thrust_source == "vehicle MPC_THR_HOVER"
    # the fake's true hover thrust is 0.49: the height integral finds it to 0.5 %
    assert res.hover_thrust_estimate == pytest.approx(0.49, abs=0.0025)
    path = tmp_path / "fly.ulg"
    write_fly_ulog(path, fl.rec, fl.s, fl.curve, scenario_to_yaml(fl.s))
    t_eng = res.engaged_at_s
    assert t_eng is not None
    window = f"{t_eng + 10:.3f}:{t_eng + 25:.3f}"
    out = CliRunner().invoke(
        app, ["analyze", str(path), "--config", str(CONFIG), "--window", window, "--json"]
    )
    assert out.exit_code == 0, out.output
    doc = json.loads(out.stdout)
    # the fake's inner loop is exactly the first-order lag the law predicts: millimetres
    assert doc["rms_xy_m"] < 0.005
    modes = {seg["mode"] for seg in doc["segments"]}
    assert "OFFBOARD" in modes and "AUTO_LOITER" in modes


@pytest.mark.parametrize("settable, interval_s", [(True, 0.1), (False, 1.0)])
def test_pilot_takeover_is_noticed_within_one_heartbeat_and_nothing_follows(
    settable: bool, interval_s: float
) -> None:
    v = FakePX4(**AIRBORNE, heartbeat_settable=settable)  # type: ignore[arg-type]
    takeover = 5.0
    v.takeover_at_s = takeover
    res, fl, link = _fly(v, duration_s=30.0)
    assert res.stop_reason == "mode_change" and res.exit_code == FLY_EXIT_CODES["mode_change"]
    latency = res.stop_t_s - takeover
    # heartbeats come every interval_s (10 Hz requested; 1 Hz where refused); plus one 2 ms step
    assert 0.0 <= latency <= interval_s + 0.003
    assert _setpoints_after(v, res.stop_t_s) == []
    after = [s for t, s in link.sent if t > res.stop_t_s and s.startswith("command")]
    assert after == []  # not even HOLD: the pilot has the vehicle
    assert res.hold_confirmed is None


def test_stream_loss_stops_after_the_timeout_and_switches_to_hold() -> None:
    v = FakePX4(**AIRBORNE, dropouts_s=((6.0, 9.0),))  # type: ignore[arg-type]
    res, _, _ = _fly(v, duration_s=30.0)
    assert res.stop_reason == "stream_lost" and res.exit_code == 13
    # the last sample came at most one position interval (10 ms at 100 Hz) before 6.0 s
    assert 6.0 + 0.3 - 0.011 <= res.stop_t_s <= 6.0 + 0.3 + 0.011
    assert res.hold_confirmed is True and res.mode_at_stop == "OFFBOARD"
    assert v.mode == ob.px4_mode(ob.PX4_MAIN_AUTO, ob.PX4_SUB_LOITER)


def test_fence_estimate_limit_and_interrupt_stop_with_their_codes() -> None:
    def push(a: tuple[float, float, float]):  # type: ignore[no-untyped-def]
        return lambda link: link.at(5.0, lambda l: setattr(l.vehicle, "push_ned_m_s2", a))

    res, _, _ = _fly(FakePX4(**AIRBORNE), duration_s=30.0, setup=push((0.0, 0.0, -14.0)))  # type: ignore[arg-type]
    assert (res.stop_reason, res.exit_code) == ("fence", 15)
    assert "height" in res.stop_detail and res.hold_confirmed is True

    res, _, _ = _fly(FakePX4(**AIRBORNE, estimate_bad_at_s=5.0), duration_s=30.0)  # type: ignore[arg-type]
    assert (res.stop_reason, res.exit_code) == ("estimate_invalid", 14)
    assert 5.0 <= res.stop_t_s <= 5.0 + 0.2 + 0.003  # ESTIMATOR_STATUS at 5 Hz

    res, _, _ = _fly(FakePX4(**AIRBORNE), duration_s=30.0, setup=push((8.0, 0.0, 0.0)))  # type: ignore[arg-type]
    assert (res.stop_reason, res.exit_code) == ("limit", 16)
    assert res.stop_detail.startswith("tilt limit active for 1.0")

    flag: dict[str, str] = {}
    res, _, _ = _fly(
        FakePX4(**AIRBORNE),  # type: ignore[arg-type]
        duration_s=30.0,
        flag=flag,
        setup=lambda link: link.at(5.0, lambda _l: flag.update(signal="SIGINT")),
    )
    assert (res.stop_reason, res.exit_code) == ("interrupted", 130)
    assert res.stop_detail == "SIGINT received" and res.hold_confirmed is True


def test_engagement_rules() -> None:
    # on the ground, no --takeoff: refuse without sending OFFBOARD
    res, _, link = _fly(FakePX4(), duration_s=5.0)
    assert res.stop_reason == "engage_failed" and "must be flying" in res.stop_detail
    assert not any(s == f"command {ob.CMD_DO_SET_MODE}" for _t, s in link.sent)
    # OFFBOARD refused by the vehicle
    res, _, _ = _fly(FakePX4(**AIRBORNE, refuse_offboard=True), duration_s=5.0)  # type: ignore[arg-type]
    assert res.stop_reason == "engage_failed" and res.exit_code == 17
    # setpoints streamed >= pre_stream_s before OFFBOARD was asked for
    v = FakePX4(**AIRBORNE)  # type: ignore[arg-type]
    res, _, link = _fly(v, duration_s=2.0)
    first_sp = min(t for t, s in link.sent if s == "attitude")
    ask = min(t for t, s in link.sent if s == f"command {ob.CMD_DO_SET_MODE}")
    assert ask - first_sp >= 1.2 - 1e-9

    # --takeoff against something that does not look simulated
    def real() -> FakePX4:
        return FakePX4(params={"MPC_THR_HOVER": (REAL32, 0.5), "SYS_HITL": (INT32, 0)})

    with pytest.raises(VehicleStateError, match="i-know-this-is-real"):
        _fly(real(), takeoff_m=1.0, duration_s=2.0)
    res, _, _ = _fly(real(), takeoff_m=1.0, duration_s=2.0, i_know_real=True)
    assert res.stop_reason == "duration"


def test_wait_for_pilot_engages_when_the_pilot_selects_offboard_and_never_asks() -> None:
    v = FakePX4(**AIRBORNE)  # type: ignore[arg-type]

    def pilot(link: FakeOffboardLink) -> None:
        link.at(4.0, lambda l: l.vehicle._set_mode(ob.px4_mode(ob.PX4_MAIN_OFFBOARD), "pilot"))

    res, _, link = _fly(v, duration_s=3.0, wait_for_pilot=True, setup=pilot)
    assert res.stop_reason == "duration" and res.engaged_at_s == pytest.approx(4.0, abs=0.11)
    asks = [s for t, s in link.sent if s == f"command {ob.CMD_DO_SET_MODE}" and t < 6.9]
    assert asks == []


def test_live_parameters_reach_the_law_and_out_of_range_is_refused() -> None:
    def sets(link: FakeOffboardLink) -> None:
        def send(name: str, value: float, ptype: int = REAL32):  # type: ignore[no-untyped-def]
            return lambda l: l.server.handle(
                SetRequest(1, ob.MAV_COMP_ID_ONBOARD_COMPUTER, name, encode(value, ptype), ptype),
                l.now(),
            )

        link.at(2.0, send("TRJ_K_F", 3.5))
        link.at(2.5, send("TRJ_A_F", 500.0))  # map max 50
        link.at(3.0, send("TRJ_DIR", -1, INT32))

    res, fl, _ = _fly(FakePX4(**AIRBORNE), duration_s=3.0, setup=sets)  # type: ignore[arg-type]
    assert fl.law is not None
    assert fl.law.position.gains.k_f == pytest.approx(3.5)
    assert fl.law.position.gains.alpha_f == pytest.approx(2.07)
    assert fl.law.position.movement.direction == "cw"
    got = [(c.name, c.accepted) for c in res.param_changes]
    assert got == [("TRJ_K_F", True), ("TRJ_A_F", False), ("TRJ_DIR", True)]
    assert "above the maximum" in res.param_changes[1].reason
    assert fl.params.server.get("TRJ_A_F") == pytest.approx(2.07)
    logged = [text for _t, _l, text in fl.rec.messages if text.startswith("parameter")]
    assert len(logged) == 3


def test_hover_thrust_from_the_config_wins_and_the_baseline_sends_position_setpoints() -> None:
    res, _, link = _fly(
        FakePX4(**AIRBORNE),  # type: ignore[arg-type]
        overrides=["trim.hover_thrust=0.49"],
        duration_s=2.0,
        baseline="px4-position",
    )
    assert res.hover_thrust_source == "config trim.hover_thrust" and res.hover_thrust == 0.49
    engaged = [s for t, s in link.sent if res.engaged_at_s and t > res.engaged_at_s + 0.1]
    assert "position" in engaged and "attitude" not in engaged


def test_odometry_as_the_position_source_flies_and_its_failure_stops() -> None:
    """ODOMETRY's body-frame velocity is rotated to NED with its own quaternion; quality -1
    is an invalid estimate."""
    v = FakePX4(**AIRBORNE, odometry_failed_at_s=6.0)  # type: ignore[arg-type]
    res, fl, _ = _fly(v, overrides=["offboard.position_source=odometry"], duration_s=30.0)
    assert (res.stop_reason, res.exit_code) == ("estimate_invalid", 14)
    assert 6.0 <= res.stop_t_s <= 6.0 + 0.01 + 0.003  # ODOMETRY at the requested 100 Hz
    rows = [r for r in fl.rec.law if r[-1] > 0]
    assert len(rows) > 300  # flew on ODOMETRY (LOCAL_POSITION_NED ignored)
    assert abs(rows[-1][23]) < 0.05  # F: still near the path when it stopped


# --- the stop hand-over on PX4's default SIH setup (HOLD refused in flight) -------------------


def _default_setup_px4(**kw):  # type: ignore[no-untyped-def]
    from quadtune.px4 import rules

    return FakePX4(setup=rules.RUN_SIH_DEFAULT, **kw)


def test_hold_refused_in_flight_hands_over_to_auto_land_and_nothing_follows() -> None:
    v = _default_setup_px4()
    res, fl, _ = _fly(v, takeoff_m=0.85, duration_s=5.0)
    assert res.stop_reason == "duration" and res.exit_code == 0
    asked = [(r["mode"], r["granted"]) for r in res.on_stop["requests"]]
    assert asked == [("AUTO_LOITER", False), ("AUTO_LAND", True)], res.on_stop
    assert res.on_stop["granted"] == "AUTO_LAND" and res.hold_confirmed is False
    last = res.on_stop["last_setpoint_t_s"]
    assert _setpoints_after(v, fl.t0 + last + 1e-6) == []  # never streamed again


def test_on_stop_land_asks_auto_land_at_once() -> None:
    v = _default_setup_px4()
    res, _, _ = _fly(v, takeoff_m=0.85, duration_s=3.0, on_stop="land")
    assert [r["mode"] for r in res.on_stop["requests"]] == ["AUTO_LAND"]
    assert res.on_stop["granted"] == "AUTO_LAND"


def test_on_stop_none_stops_the_stream_and_asks_for_nothing() -> None:
    v = _default_setup_px4()
    res, fl, _ = _fly(v, takeoff_m=0.85, duration_s=3.0, on_stop="none")
    assert res.on_stop["requests"] == [] and res.on_stop["granted"] is None
    assert "failsafe" in res.on_stop["note"]
    assert _setpoints_after(v, fl.t0 + res.stop_t_s + 1e-6) == []


def test_a_stock_setup_keeps_hold() -> None:
    v = FakePX4()  # HOLD granted (run-sih --stock, a vehicle with a global position)
    res, _, _ = _fly(v, takeoff_m=0.85, duration_s=3.0)
    assert [r["mode"] for r in res.on_stop["requests"]] == ["AUTO_LOITER"]
    assert res.on_stop["granted"] == "AUTO_LOITER" and res.hold_confirmed is True


def test_fly_reports_its_tracking_by_the_estimate() -> None:
    v = FakePX4()
    res, _, _ = _fly(v, takeoff_m=0.85, duration_s=25.0)
    tr = res.tracking
    assert tr["steady"]["window_s"][0] == pytest.approx(
        tr["engaged"]["window_s"][0] + 10.0, abs=0.05
    )
    assert tr["steady"]["rms_xy_m"] < 0.01 and 0.95 < tr["steady"]["speed_frac_of_v_ref"] < 1.05
