"""analyze: the flown part (tracking interval, steady headline, laps, guarantee, direction, signs)
on a stock-PX4-like circle flight, on a simulated flight and on the shared real logs."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from helpers.flights import circle_lap_window, write_px4_circle_flight
from helpers.samples import V116
from typer.testing import CliRunner

from quadtune.analysis.result import AnalyzeOptions
from quadtune.cli import app
from quadtune.commands.analyze import analyze_log
from quadtune.render.analyze import result_to_json

REPO = Path(__file__).resolve().parents[2]
CIRCLE = REPO / "configs" / "thesis_circle.yaml"
ANALYZE_PAGE = (REPO / "docs" / "commands" / "analyze.md").read_text(encoding="utf-8")
runner = CliRunner()


@pytest.fixture(scope="module")
def px4_circle(tmp_path_factory) -> Path:
    return write_px4_circle_flight(tmp_path_factory.mktemp("px4c") / "circle.ulg")


@pytest.fixture(scope="module")
def px4_circle_doc(px4_circle) -> dict:
    return result_to_json(analyze_log(px4_circle, AnalyzeOptions(config=CIRCLE)))


def test_circle_flight_finds_its_laps_and_a_steady_headline(px4_circle, px4_circle_doc) -> None:
    """No --window: three complete laps, and the steady RMS within 10 % of the RMS over the
    commanded lap window (the number a user would get with that window by hand)."""
    doc = px4_circle_doc
    laps = doc["laps"]
    assert sum(lap["complete"] for lap in laps) == 3
    assert len(laps) == 3
    lap_window = circle_lap_window(3)
    by_hand = result_to_json(
        analyze_log(px4_circle, AnalyzeOptions(config=CIRCLE, window_s=lap_window))
    )
    for key in ("rms_xy_m", "rms_z_m"):
        assert doc["steady"][key] == pytest.approx(by_hand[key], rel=0.10), key
    # take-off and AUTO_LAND (z setpoint 2.3 m below the ground) stay out of the headline
    assert doc["headline"]["part"] == "steady"
    t0, t1 = doc["steady"]["window_s"]
    t_land = lap_window[1] + 1.0  # AUTO_LAND starts 1 s after the laps
    assert t0 >= 6.0 and t1 < t_land + 0.2  # vehicle_status at 5 Hz
    assert doc["tracking_interval"]["mode"] == "OFFBOARD"
    assert doc["max_z_m"] > 0.5 > doc["steady"]["max_z_m"]
    assert doc["direction"]["flown"] == "as_configured"
    # the tracked part starts where the setpoint starts along the circle, not at OFFBOARD
    assert doc["tracked"]["source"] == "setpoint"
    assert doc["tracked"]["window_s"][0] == pytest.approx(lap_window[0], abs=0.15)
    assert doc["laps"][0]["window_s"][0] == pytest.approx(lap_window[0], abs=0.5)
    assert doc["transient"]["window_s"][0] == pytest.approx(lap_window[0], abs=0.15)
    assert doc["headline"]["rms_xy_m"] == pytest.approx(by_hand["rms_xy_m"], rel=0.05)
    assert [s["v_ref_m_s"] for s in doc["stretches"]] == [pytest.approx(0.3, abs=0.01)]


def test_reversed_circle_flown_inside_is_reported(tmp_path) -> None:
    """Clockwise against the config's ccw, 3 cm inside: the direction and its fix are said, the
    signed mean cross-track is about -0.03 m while its RMS is unsigned."""
    log = write_px4_circle_flight(tmp_path / "rev.ulg", reverse=True, inside_m=0.03)
    res = runner.invoke(app, ["analyze", str(log), "--config", str(CIRCLE), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["direction"]["flown"] == "reversed"
    assert any("movement.direction: cw" in w for w in doc["warnings"])
    steady = doc["steady"]
    assert steady["mean_xy_m"] == pytest.approx(-0.03, abs=0.005)
    assert steady["rms_xy_m"] == pytest.approx(0.03, abs=0.006)
    # against the config the speed error is about 2 v_ref; flown the other way it is small
    assert steady["rms_speed_m_s"] > 0.5
    assert doc["direction"]["rms_speed_flown_m_s"] < 0.15
    assert sum(lap["complete"] for lap in doc["laps"]) == 3


def test_without_config_the_headline_is_where_the_setpoint_moves(px4_circle) -> None:
    """No curve: the headline is the setpoint's horizontal motion (the laps), not the OFFBOARD
    hold before them nor the take-off and landing."""
    doc = result_to_json(analyze_log(px4_circle))
    assert doc["headline"]["part"] == "tracked"
    t0, t1 = doc["headline"]["window_s"]
    lap_window = circle_lap_window(3)
    assert t0 == pytest.approx(lap_window[0], abs=0.15)
    assert t1 == pytest.approx(lap_window[1], abs=0.15)
    modes = {s["mode"]: s for s in doc["segments"]}
    assert set(modes) == {"AUTO_TAKEOFF", "OFFBOARD", "AUTO_LAND"}
    assert doc["headline"]["n_samples"] < modes["OFFBOARD"]["n_samples"]
    assert doc["steady"] is None and doc["laps"] == []


def test_simulated_flight_matches_its_metrics(tmp_path) -> None:
    """The guaranteed transient from the tracking start equals simulate's (same state, same
    gains), and the steady cross-track RMS is within 10 % of metrics.json's."""
    res = runner.invoke(
        app, ["simulate", str(CIRCLE), "--out", str(tmp_path), "--json", "--no-plots"]
    )
    assert res.exit_code == 0, res.output
    metrics = json.loads(res.stdout)
    doc = result_to_json(analyze_log(tmp_path / "thesis_circle.ulg", AnalyzeOptions(config=CIRCLE)))
    g = doc["guarantee"]
    assert g["t0_s"] == 0.0
    for k in "FZV":
        assert g["settle_times_guaranteed_s"][k] == pytest.approx(
            metrics["settle_times_guaranteed_s"][k], abs=1e-9
        )
        assert g["settle_times_s"][k] == pytest.approx(metrics["settle_times_s"][k], abs=1e-9)
        assert g["transient_gap_max"][k] == pytest.approx(metrics["transient_gap_max"][k], rel=1e-9)
    assert doc["steady"]["rms_xy_m"] == pytest.approx(metrics["rms_xy_m"], rel=0.10)
    # 30 s at 0.3 m/s on a 2.51 m circle: 3 complete laps and a partial fourth
    assert [lap["complete"] for lap in doc["laps"]] == [True, True, True, False]


def test_real_logs_keep_take_off_and_return_out_of_the_headline(ulog_samples) -> None:
    """v1.15 SITL: AUTO_TAKEOFF -> AUTO_LOITER -> AUTO_RTL; v1.16 real: POSCTL then OFFBOARD."""
    sitl = result_to_json(
        analyze_log(ulog_samples / "px4v1.15dev_sitl_quad_takeoff_loiter_rtl.ulg")
    )
    loiter = [s for s in sitl["segments"] if s["mode"] == "AUTO_LOITER"]
    assert sitl["headline"]["n_samples"] == sum(s["n_samples"] for s in loiter) > 0
    t0, t1 = sitl["headline"]["window_s"]
    assert loiter[0]["t0_s"] <= t0 and t1 <= loiter[-1]["t1_s"]
    real = result_to_json(analyze_log(ulog_samples / V116))
    assert real["headline"]["n_samples"] == real["n_samples"]  # every mode there tracks
    # a hover against the circle config: analysed, the direction undetermined
    cfg = result_to_json(analyze_log(ulog_samples / V116, AnalyzeOptions(config=CIRCLE)))
    assert cfg["direction"]["flown"] == "undetermined"
    assert cfg["headline"] is not None


def test_every_new_json_key_is_defined_on_the_analyze_page(px4_circle_doc) -> None:
    section = ANALYZE_PAGE
    doc = px4_circle_doc
    keys = set(doc) | set(doc["steady"]) | set(doc["laps"][0]) | set(doc["guarantee"])
    keys |= set(doc["tracking_interval"]) | set(doc["direction"]) | set(doc["headline"])
    missing = sorted(k for k in keys if not re.search(rf"`{re.escape(k)}[`\[ ]", section))
    assert missing == []


def test_signed_cross_track_signs() -> None:
    """+ outside a closed curve whichever way it is flown; + left of travel on an open one."""
    from quadtune.core.metrics import signed_cross_track
    from quadtune.core.params import Trajectory
    from quadtune.core.trajectory import build_curve

    circle = build_curve(Trajectory(shape="circle", center_m=(0.0, 0.0), radius_m=1.0))
    pts = np.array([[1.2, 0.0], [0.0, -0.9]])  # outside (north), inside (west)
    for d in ("ccw", "cw"):
        assert signed_cross_track(circle, pts, d) == pytest.approx([0.2, -0.1], abs=1e-9)
    line = build_curve(Trajectory(shape="line", point_m=(0.0, 0.0), heading_deg=0.0))
    # travelling north (heading 0, ccw keeps the configured heading): west is on the left
    left = signed_cross_track(line, np.array([[0.0, -0.5]]), "ccw")
    right = signed_cross_track(line, np.array([[0.0, 0.5]]), "ccw")
    assert left[0] == pytest.approx(0.5) and right[0] == pytest.approx(-0.5)


def test_time_plots_shade_modes_keep_the_window_and_legends_off_the_data(px4_circle) -> None:
    from quadtune.plots.analyze import figures

    window = (10.0, 20.0)
    r = analyze_log(px4_circle, AnalyzeOptions(config=CIRCLE, window_s=window))
    figs = figures(r)
    for name in ("altitude", "tracking_error", "speed_error", "attitude", "rates", "thrust_motors"):
        fig = figs[name]
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
        for ax in fig.axes:
            assert ax.get_xlim() == pytest.approx(window), name
            spans = [p for p in ax.patches if p.get_alpha() == pytest.approx(0.12)]
            assert len(spans) >= 3, name  # AUTO_TAKEOFF, OFFBOARD, AUTO_LAND shaded
            legend = ax.get_legend()
            if legend is not None:
                box, inner = legend.get_window_extent(renderer), ax.get_window_extent(renderer)
                assert box.x0 >= inner.x1 - 1, f"{name}: legend over the data"
    # the map holds the whole path, the landing drift to 1.7 m east included, and the take-off
    ax_map = figs["path_3d_xy"].axes[1]
    (x0, x1), (y0, y1) = ax_map.get_xlim(), ax_map.get_ylim()
    assert x1 > 1.7 and x0 < 0.6 - 0.4
    pos = r.track.pos_ned_m
    assert x0 < pos[0, 1] < x1 and y0 < pos[0, 0] < y1
    labels = ax_map.get_legend_handles_labels()[1]
    assert "lap starts" in labels and any(lb.startswith("steady from") for lb in labels)
