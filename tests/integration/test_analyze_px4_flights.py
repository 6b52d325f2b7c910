"""analyze on real stock-PX4 SIH circle flights with known commanded windows (tests/data/px4_sih):
the tracked part from the setpoints, laps from the trajectory's start, a headline equal to the
RMS over the commanded laps, one row per constant-reference stretch, and the log's own state
(invalid estimator samples, nav_state after disarm, a browning-out battery)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers.flights import write_trim_hover_log
from helpers.samples import V115
from typer.testing import CliRunner

from quadtune.analysis.result import AnalyzeOptions
from quadtune.cli import app
from quadtune.commands.analyze import analyze_log
from quadtune.core.numbers import fixed
from quadtune.render.analyze import render_text, result_to_json

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "tests" / "data" / "px4_sih"
CIRCLE = REPO / "configs" / "thesis_circle.yaml"
FLIGHTS = ("sih_circle_v0p3", "sih_circle_v1p5", "sih_circle_v0p3_to0p6")
runner = CliRunner()


def _sidecar(name: str) -> dict:
    return json.loads((DATA / f"{name}.json").read_text(encoding="utf-8"))


def _windows(name: str) -> dict[str, tuple[float, float]]:
    return {w["name"]: (w["t0_s"], w["t1_s"]) for w in _sidecar(name)["windows"]}


def _laps(name: str) -> list[tuple[float, float]]:
    return [v for k, v in _windows(name).items() if k.startswith("lap")]


def _options(name: str, **kw) -> AnalyzeOptions:
    side = _sidecar(name)
    overrides = (
        f"movement.direction={side['direction']}",
        f"movement.v_ref_m_s={side['v_ref_m_s']}",
    )
    return AnalyzeOptions(config=CIRCLE, overrides=overrides, **kw)


@pytest.fixture(scope="module")
def docs() -> dict[str, dict]:
    return {n: result_to_json(analyze_log(DATA / f"{n}.ulg", _options(n))) for n in FLIGHTS}


@pytest.mark.parametrize("name", FLIGHTS)
def test_laps_start_at_the_commanded_start_and_the_headline_is_the_commanded_laps(
    docs, name
) -> None:
    doc = docs[name]
    commanded = _laps(name)
    assert doc["tracked"]["source"] == "setpoint"
    laps = doc["laps"]
    assert len(laps) == len(commanded) and all(lap["complete"] for lap in laps)
    for lap, (t0, _) in zip(laps, commanded, strict=True):
        assert lap["window_s"][0] == pytest.approx(t0, abs=0.5)
    window = (commanded[0][0], commanded[-1][1])
    by_hand = result_to_json(analyze_log(DATA / f"{name}.ulg", _options(name, window_s=window)))
    head = doc["headline"]
    assert head["rms_xy_m"] == pytest.approx(by_hand["rms_xy_m"], rel=0.05)
    assert head["rms_z_m"] == pytest.approx(by_hand["rms_z_m"], rel=0.05)
    # take-off, transit, the holds and the landing are never in it
    w = _windows(name)
    h0, h1 = head["window_s"]
    assert h0 >= w["hold_start"][1] - 0.05 and h1 <= w["hold_end"][0] + 0.05


def test_the_fast_flight_never_settles_and_its_headline_is_inside_the_commanded_laps(docs):
    name = "sih_circle_v1p5"
    doc = docs[name]
    commanded = _laps(name)
    assert doc["steady"] is None and doc["headline"]["part"] == "tracked"
    h0, h1 = doc["headline"]["window_s"]
    assert commanded[0][0] <= h0 < h1 <= commanded[-1][1]
    # the vehicle cuts across the circle: the direction is the commanded one, not "reversed"
    assert doc["direction"]["flown"] == "as_configured"
    assert any("the whole tracked part" in w for w in doc["warnings"])


def test_a_speed_step_gives_one_stretch_per_speed(docs, tmp_path) -> None:
    name = "sih_circle_v0p3_to0p6"
    stretches = docs[name]["stretches"]
    assert [s["v_ref_m_s"] for s in stretches] == [
        pytest.approx(0.3, abs=0.01),
        pytest.approx(0.6, abs=0.01),
    ]
    step = _windows(name)["lap3"][0]
    assert stretches[1]["window_s"][0] == pytest.approx(step, abs=0.5)
    # against its own v_ref the speed error of each stretch is small
    assert all(s["rms_speed_m_s"] < 0.2 for s in stretches)
    csv = tmp_path / "t.csv"
    args = ["analyze", str(DATA / f"{name}.ulg"), str(DATA / "sih_circle_v0p3.ulg"), "-c"]
    args += [str(CIRCLE), "--set", "movement.direction=cw", "--jobs", "1", "--csv", str(csv)]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    table = pd.read_csv(csv)
    heads = table[~table["is_segment"]]
    assert list(heads["segment"]) == ["stretch 1", "stretch 2", "tracked"]
    assert list(heads["v_ref_m_s"].round(2)) == [0.3, 0.6, 0.3]


@pytest.mark.parametrize("name", FLIGHTS)
def test_the_logs_own_state_is_taken_honestly(name) -> None:
    r = analyze_log(DATA / f"{name}.ulg", _options(name))
    # PX4 reads OFFBOARD again after AUTO_LAND and disarm: no segment, none of zero length
    assert [s.mode for s in r.segments] == ["OFFBOARD", "AUTO_LAND"]
    assert all(s.t1_s > s.t0_s for s in r.segments)
    assert not any("impossible values" in w for w in r.warnings)
    assert r.log.px4_version == "git a70a5583"  # a dev build, named by its git hash
    assert r.battery is not None and r.battery.problem is None and r.battery.min_v > 10
    text = render_text(r)
    assert "Rejected hover candidates" not in text  # no hover was asked for
    assert not re.search(r"-0\.0+(?![0-9])", text)  # no -0.0


def test_invalid_estimator_samples_are_counted_not_warned(ulog_samples) -> None:
    r = analyze_log(ulog_samples / V115)
    assert not any("impossible values" in w for w in r.warnings)
    assert r.log.invalid_ignored == {"hover_thrust_est": 19}
    assert result_to_json(r)["log"]["invalid_samples_ignored"] == {"hover_thrust_est": 19}
    assert np.isfinite(r.log.hover_thrust_est.values).all()


def _battery(ts_us: np.ndarray, volts: np.ndarray):
    from quadtune.ulog.writer import TopicData

    fields = (("uint64_t", "timestamp"), ("float", "voltage_v"), ("uint8_t", "warning"))
    cols = {
        "timestamp": ts_us,
        "voltage_v": volts.astype(np.float32),
        "warning": np.zeros(ts_us.size, np.uint8),
    }
    return TopicData("battery_status", fields, cols)


def test_a_battery_at_0_v_is_reported_and_trim_refuses_the_hover(tmp_path) -> None:
    ts = (1_000_000 + np.arange(0, 20.0, 0.5) * 1e6).astype(np.uint64)
    log = write_trim_hover_log(tmp_path / "brownout.ulg", extra=(_battery(ts, np.zeros(ts.size)),))
    r = analyze_log(log)
    assert r.battery is not None and r.battery.n_brownout == ts.size
    assert any("0.5 V or less" in w for w in r.warnings)
    res = runner.invoke(app, ["trim", str(log)])
    assert res.exit_code == 7
    (line,) = res.stderr.splitlines()
    assert line.startswith("error:") and "refusing the hover" in line and "brownout" in line
    ok = write_trim_hover_log(tmp_path / "ok.ulg", extra=(_battery(ts, np.full(ts.size, 16.0)),))
    assert runner.invoke(app, ["trim", str(ok)]).exit_code == 0


def test_fixed_never_writes_minus_zero() -> None:
    assert fixed(-0.04) == "0.0" and fixed(-0.06) == "-0.1" and fixed(float("nan")) == "-"


def test_piped_tables_keep_their_column_names(capsys) -> None:
    from rich.table import Table

    from quadtune.render import print_renderables

    t = Table()
    names = [f"significant column {i}" for i in range(12)]
    for n in names:
        t.add_column(n)
    t.add_row(*map(str, range(12)))
    print_renderables([t])
    out = capsys.readouterr().out
    assert all(n in out for n in names) and "…" not in out


def test_flys_own_log_gives_the_tracked_part_and_a_stretch_per_gain_change(tmp_path) -> None:
    """A fake flight whose k_f is changed in flight (``upload --component 191``): the tracked
    part is fly's engagement, and the change starts a second stretch that names it."""
    from helpers.fake_px4 import FakeOffboardLink, FakePX4

    from quadtune.commands.fly import run_flight
    from quadtune.config import load_config, scenario_to_yaml
    from quadtune.mavlink import offboard as ob
    from quadtune.mavlink.param_server import SetRequest
    from quadtune.mavlink.params import REAL32, encode
    from quadtune.offboard.flight import Flight, FlyOptions
    from quadtune.ulog.fly_log import write_fly_ulog

    s = load_config(CIRCLE)
    link = FakeOffboardLink(FakePX4())
    request = SetRequest(1, ob.MAV_COMP_ID_ONBOARD_COMPUTER, "TRJ_K_F", encode(3.0, REAL32), REAL32)
    link.at(20.0, lambda lk: lk.server.handle(request, lk.now()))
    fl = Flight(s, link, FlyOptions(takeoff_m=0.85, duration_s=25.0, land=True), "fake")
    res = run_flight(fl)
    path = tmp_path / "fly.ulg"
    write_fly_ulog(path, fl.rec, fl.s, fl.curve, scenario_to_yaml(fl.s))
    doc = result_to_json(analyze_log(path, AnalyzeOptions(config=CIRCLE)))
    assert doc["tracked"]["source"] == "fly_events"
    assert doc["tracked"]["window_s"][0] == pytest.approx(res.engaged_at_s, abs=0.05)
    (change,) = res.param_changes
    one, two = doc["stretches"]
    assert one["parameters"] == {"TRJ_K_F": pytest.approx(s.gains.k_f)}
    assert two["parameters"] == {"TRJ_K_F": pytest.approx(3.0)}
    assert two["window_s"][0] == pytest.approx(change.t_s, abs=0.05)
    assert one["v_ref_m_s"] == two["v_ref_m_s"] == pytest.approx(0.3)


def test_a_short_hold_is_never_picked_over_a_long_poor_flight(tmp_path) -> None:
    """Nothing runs along the curve (the flight is metres off it): the fallback interval is the
    long OFFBOARD flight, not the 2 s AUTO_LOITER hold before it, and the warning says why."""
    from helpers.flights import write_synthetic_flight

    log = write_synthetic_flight(tmp_path / "poor.ulg", nav_states=((0.0, 4), (4.0, 14)))
    doc = result_to_json(analyze_log(log, AnalyzeOptions(config=CIRCLE)))
    assert doc["tracked"] is None
    assert doc["tracking_interval"]["mode"] == "OFFBOARD"
    assert any("no part of the flight runs along the curve" in w for w in doc["warnings"])


def test_without_setpoints_the_tracked_part_is_the_on_curve_progress(tmp_path) -> None:
    """No setpoint and no fly events: the vehicle's own progress along the curve at about v_ref
    gives the tracked part (the synthetic circle's laps from 8 s)."""
    from helpers.flights import circle_lap_window, write_px4_circle_flight

    from quadtune.analysis.tracked import find_tracked
    from quadtune.config import load_config
    from quadtune.core.movement import MovementField
    from quadtune.core.trajectory import build_curve
    from quadtune.ulog.reader import load_flight
    from quadtune.ulog.segments import flight_mask

    log = load_flight(write_px4_circle_flight(tmp_path / "c.ulg"))
    cfg = load_config(CIRCLE)
    curve = build_curve(cfg.trajectory, tuple(cfg.initial.pos_ned_m[:2]))
    field = MovementField(cfg.movement)
    t = log.pos_ned_m.t_s
    found = find_tracked(
        t, log.pos_ned_m.values, flight_mask(log, t), curve,
        curve.trace_sign(cfg.movement.direction),
        lambda xy: np.asarray(field.refs(xy[:, 0], xy[:, 1])[1], dtype=float),
        None, None, None,
    )  # fmt: skip
    assert found is not None and found.source == "on_curve"
    t0, t1 = circle_lap_window(3)
    assert found.t0_s == pytest.approx(t0, abs=0.5) and found.t1_s == pytest.approx(t1, abs=0.5)
    assert [s.v_ref_m_s for s in found.stretches] == [pytest.approx(0.3, abs=0.02)]


def test_a_config_of_the_other_direction_still_finds_the_laps() -> None:
    """The shipped thesis circle is counter-clockwise, the flights clockwise: the same tracked
    part and laps, the direction reported reversed with its fix, never the final hold."""
    name = "sih_circle_v0p3"
    doc = result_to_json(analyze_log(DATA / f"{name}.ulg", AnalyzeOptions(config=CIRCLE)))
    assert doc["tracked"]["source"] == "setpoint" and doc["direction"]["flown"] == "reversed"
    commanded = _laps(name)
    assert [lap["window_s"][0] for lap in doc["laps"]] == [
        pytest.approx(t0, abs=0.5) for t0, _ in commanded
    ]
    assert any("movement.direction: cw" in w for w in doc["warnings"])


def test_a_setpoint_logged_twice_as_often_as_sent_still_moves() -> None:
    """Logged at 50 Hz, sent at 25 Hz: every value twice. The repeats are not stops."""
    from quadtune.analysis.tracked import moving_setpoint

    t = np.arange(0.0, 20.0, 0.02)
    sent = np.floor(t / 0.04) * 0.04  # the value of the last setpoint sent
    east = np.where((sent >= 5.0) & (sent <= 15.0), 0.3 * (sent - 5.0), 0.0)
    east[sent > 15.0] = 3.0
    sp = np.column_stack([np.zeros(t.size), east, np.full(t.size, -1.0)])
    span = moving_setpoint(t, sp)
    assert span is not None
    assert span[0] == pytest.approx(5.04, abs=0.03) and span[1] == pytest.approx(15.0, abs=0.05)


def test_the_headline_by_the_truth_is_in_the_estimators_frame() -> None:
    """The headline by SIH's truth, recomputed from the log with pyulog and numpy alone: the
    truth moved north and east by the two topics' ref_lat/ref_lon difference, then
    | |p - c| - r | on the 0.4 m circle over analyze's own truth window. No common vertical
    (run-sih's range-finder height): no true altitude error."""
    import math

    from pyulog import ULog

    log = DATA / "sih_circle_v0p3.ulg"
    doc = result_to_json(analyze_log(log, AnalyzeOptions(config=REPO / "configs/sih_circle.yaml")))
    truth = doc["truth"]
    assert truth["part"] == doc["headline"]["part"]
    assert truth["rms_z_m"] is None and truth["origin_offset_m"][2] is None
    u = ULog(str(log), message_name_filter_list=[
        "vehicle_local_position", "vehicle_local_position_groundtruth"])  # fmt: skip
    d = {x.name: x.data for x in u.data_list if x.multi_id == 0}
    est, gt = d["vehicle_local_position"], d["vehicle_local_position_groundtruth"]
    lat_e = est["ref_lat"][np.isfinite(est["ref_lat"])][-1]
    lon_e = est["ref_lon"][np.isfinite(est["ref_lon"])][-1]
    north = math.radians(gt["ref_lat"][-1] - lat_e) * 6_371_000.0
    east = math.radians(gt["ref_lon"][-1] - lon_e) * 6_371_000.0 * math.cos(math.radians(lat_e))
    assert truth["origin_offset_m"][:2] == pytest.approx([north, east], abs=1e-6)
    assert math.hypot(north, east) > 0.1  # the two origins are really apart on this log
    t_s = (gt["timestamp"].astype(np.int64) - doc["log"]["start_timestamp_us"]) / 1e6
    t0, t1 = truth["window_s"]
    m = (t_s >= t0) & (t_s <= t1)
    rel = np.c_[gt["x"][m] + north, gt["y"][m] + east] - np.array([-0.65, 0.6])
    rms = float(np.sqrt(np.mean((np.hypot(*rel.T) - 0.4) ** 2)))
    assert int(m.sum()) == truth["n_samples"]
    assert truth["rms_xy_m"] == pytest.approx(rms, rel=1e-6)
    # unshifted, the truth would read the origins' offset as tracking error
    raw = np.c_[gt["x"][m], gt["y"][m]] - np.array([-0.65, 0.6])
    assert float(np.sqrt(np.mean((np.hypot(*raw.T) - 0.4) ** 2))) > 1.3 * rms


def test_no_truth_in_a_real_flight(ulog_samples) -> None:
    from helpers.samples import V116

    assert result_to_json(analyze_log(ulog_samples / V116))["truth"] is None
