"""quadtune analyze: the metric definitions, the outputs and the CLI on real and broken logs."""

from __future__ import annotations

import base64
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers.samples import APPENDED, BENCH, GOOD, V18, V116
from helpers.timing import scaled_s
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pyulog import ULog
from typer.testing import CliRunner

from quadtune.analysis.result import AnalyzeOptions
from quadtune.cli import app
from quadtune.commands.analyze import analyze_log
from quadtune.core.errors import (
    CorruptLogError,
    MissingTopicError,
    NoFlightError,
    NotAULogError,
    QuadtuneError,
)
from quadtune.render.analyze import render_text, result_to_json

REPO = Path(__file__).resolve().parents[2]
GOLDEN = REPO / "tests" / "golden"


def _recompute_px4_rms(path: Path) -> tuple[float, float, int]:
    """rms_xy_m as docs/commands/analyze.md defines it, from pyulog alone, as a reader would."""
    u = ULog(str(path))
    start = u.start_timestamp

    def t_of(d):
        return (d.data["timestamp"].astype(np.int64) - start) / 1e6

    lp = u.get_dataset("vehicle_local_position")
    t = t_of(lp)
    pos = np.column_stack([lp.data[k].astype(float) for k in "xyz"])
    names = {d.name for d in u.data_list}
    sp_cols = None
    if "trajectory_setpoint" in names:
        d = u.get_dataset("trajectory_setpoint")
        keys = (
            ["position[0]", "position[1]", "position[2]"]
            if "position[0]" in d.data
            else list("xyz")
        )
        sp_cols = (t_of(d), np.column_stack([d.data[k].astype(float) for k in keys]))
        if not np.isfinite(sp_cols[1]).all(axis=1).any():
            sp_cols = None
    if sp_cols is None:
        d = u.get_dataset("vehicle_local_position_setpoint")
        sp_cols = (t_of(d), np.column_stack([d.data[k].astype(float) for k in "xyz"]))
    t_sp, sp = sp_cols
    ref = np.column_stack(
        [np.interp(t, t_sp, sp[:, k], left=np.nan, right=np.nan) for k in range(3)]
    )

    def held(name, field):
        d = u.get_dataset(name)
        ts, v = t_of(d), d.data[field]
        i = np.searchsorted(ts, t, side="right") - 1
        return np.where(i >= 0, v[np.maximum(i, 0)], -1)

    kept = (held("vehicle_status", "arming_state") == 2) & (
        held("vehicle_land_detected", "landed") == 0
    )
    kept &= np.isfinite(ref).all(axis=1)
    d = pos[kept] - ref[kept]
    return (
        float(np.sqrt(np.mean(d[:, 0] ** 2 + d[:, 1] ** 2))),
        float(np.sqrt(np.mean(d[:, 2] ** 2))),
        int(kept.sum()),
    )


@pytest.mark.parametrize("name", GOOD)
def test_px4_setpoint_rms_matches_the_documented_definition(ulog_samples, name):
    r = analyze_log(ulog_samples / name)
    rms_xy, rms_z, n = _recompute_px4_rms(ulog_samples / name)
    assert r.tracking.n_samples == n > 0
    # the same arithmetic in another order: agreement to rounding, 1e-12 relative
    assert r.tracking.rms_xy_m == pytest.approx(rms_xy, rel=1e-12)
    assert r.tracking.rms_z_m == pytest.approx(rms_z, rel=1e-12)


def test_known_offset_gives_known_rms(synthetic_flight):
    r = analyze_log(synthetic_flight(offset_ned_m=(0.03, 0.04, -0.02)))
    # positions are float32 around 1-4 m (resolution 2.4e-7 m): 1e-6 m absolute
    assert r.tracking.rms_xy_m == pytest.approx(0.05, abs=1e-6)
    assert r.tracking.rms_z_m == pytest.approx(0.02, abs=1e-6)
    assert r.tracking.rms_axis_m[0] == pytest.approx(0.03, abs=1e-6)
    assert r.tracking.max_xy_m == pytest.approx(0.05, abs=1e-6)
    # kept: airborne 2..28 s at 50 Hz (armed 1..29 covers it) -> 1300 samples
    assert r.tracking.n_samples == 1300


def test_no_extrapolation_outside_the_setpoint_range(synthetic_flight):
    r = analyze_log(synthetic_flight(setpoint_s=(10.0, 20.0)))
    kept_t = r.track.t_s[r.track.kept]
    # setpoint samples at 10.0 .. 19.9 s: position samples outside are not compared
    assert kept_t.min() == pytest.approx(10.0) and kept_t.max() == pytest.approx(19.9)


def test_per_mode_segments_split_the_kept_samples(synthetic_flight):
    r = analyze_log(synthetic_flight(offset_ned_m=(0.1, 0, 0)))
    modes = [(s.mode, s.tracking.n_samples) for s in r.segments]
    # POSCTL 0..10 s holds kept samples 2..10 s (400), OFFBOARD 10..28 s (900)
    assert modes == [("POSCTL", 400), ("OFFBOARD", 900)]
    assert sum(n for _, n in modes) == r.tracking.n_samples


def test_static_attitude_error_and_ci(synthetic_flight):
    r = analyze_log(synthetic_flight(att_error_deg=(0.5, -0.25, 0.0)))
    (h,) = r.hover
    roll, pitch, yaw = h.static_error_deg
    # E = actual - setpoint (the sign trim uses): the setpoint is the actual attitude plus the
    # offset, so E is minus the offset, exact up to float32 quaternions (1e-7 rad = 6e-6 deg)
    assert roll.mean == pytest.approx(-0.5, abs=1e-4)
    assert pitch.mean == pytest.approx(0.25, abs=1e-4)
    assert roll.ci_low <= -0.5 <= roll.ci_high
    assert roll.n == h.n_samples and 0 < roll.n_eff <= roll.n
    assert r.attitude.mean_deg[0] == pytest.approx(-0.5, abs=1e-4)


def test_yaw_error_is_wrapped(synthetic_flight):
    r = analyze_log(synthetic_flight(yaw_deg=179.0, att_error_deg=(0, 0, 3.0)))
    # actual 179 deg against setpoint 182 deg = -178 deg: E = -3 deg, not +357
    assert r.attitude.mean_deg[2] == pytest.approx(-3.0, abs=1e-3)
    assert r.attitude.max_deg[2] < 3.1


def test_window_restricts_samples_inclusively(synthetic_flight):
    path = synthetic_flight(offset_ned_m=(0.1, 0, 0))
    r = analyze_log(path, AnalyzeOptions(window_s=(10.0, 12.0)))
    assert r.tracking.n_samples == 101  # 10.00 .. 12.00 s at 50 Hz, both ends included
    assert r.window_s == (10.0, 12.0)
    assert [h.source for h in r.hover] == ["window"]


def test_config_reference_cross_track(tmp_path):
    """Positions on a circle 5 cm outside the configured one: cross-track 0.05 m everywhere."""
    from helpers.flights import write_synthetic_flight

    from quadtune.config import load_config
    from quadtune.ulog.px4_msgs import topic

    cfg_path = REPO / "configs" / "thesis_circle.yaml"
    cfg = load_config(cfg_path)
    c, rad, z_ref = cfg.trajectory.center_m, cfg.trajectory.radius_m, cfg.movement.z_ref_m
    t = np.arange(0, 30, 0.02)
    ang = 0.75 * t
    n = t.size
    pos = {
        "timestamp": (1_000_000 + np.round(t * 1e6)).astype(np.uint64),
        "x": c[0] + (rad + 0.05) * np.cos(ang),
        "y": c[1] + (rad + 0.05) * np.sin(ang),
        "z": np.full(n, -(z_ref + 0.01)),
        "vx": -(rad + 0.05) * 0.75 * np.sin(ang),
        "vy": (rad + 0.05) * 0.75 * np.cos(ang),
        "vz": np.zeros(n),
    }
    path = write_synthetic_flight(
        tmp_path / "circle.ulg",
        omit=("vehicle_local_position",),
        extra=(topic("vehicle_local_position", pos),),
    )
    r = analyze_log(path, AnalyzeOptions(config=cfg_path))
    assert r.reference == "config"
    # float32 positions near 1 m: 1e-6 m
    assert r.tracking.rms_xy_m == pytest.approx(0.05, abs=1e-6)
    assert r.tracking.rms_z_m == pytest.approx(0.01, abs=1e-6)
    assert math.isfinite(r.tracking.rms_speed_m_s)
    doc = result_to_json(r)
    assert set(doc["axes"]) == {"cross_track", "altitude", "speed"}


def test_json_schema(ulog_samples):
    doc = result_to_json(analyze_log(ulog_samples / V116))
    text = json.dumps(doc, allow_nan=False)  # NaN is written as null
    assert json.loads(text) == doc
    for key in ("rms_xy_m", "rms_z_m", "n_samples", "window_s", "segments", "hover_segments",
                "warnings"):  # fmt: skip
        assert key in doc
    assert doc["schema"] == "quadtune.analyze/1"
    # armed in POSCTL; the POSCTL PX4 reports after disarming is no segment
    assert [s["mode"] for s in doc["segments"]] == ["POSCTL", "OFFBOARD"]
    off = doc["segments"][1]
    assert off["n_samples"] == doc["n_samples"]  # every kept sample is in OFFBOARD
    assert off["axes"]["z"]["rms_m"] == pytest.approx(doc["axes"]["z"]["rms_m"], rel=1e-12)
    assert off["attitude"]["n_samples"] > 0 and len(off["attitude"]["max_deg"]) == 3
    assert doc["segments"][0]["axes"]["x"]["rms_m"] is None  # no kept sample: null, not NaN
    h = doc["hover_segments"][1]
    assert len(h["attitude_static_error_deg"]) == 3
    for mean, (lo, hi) in zip(
        h["attitude_static_error_deg"], h["attitude_static_error_ci_deg"], strict=True
    ):
        assert lo <= mean <= hi
    assert h["ci_method"] == "iat" and h["ci_level"] == 0.95


@pytest.mark.parametrize("name", [V116, V18])
def test_golden_text_summary(ulog_samples, name, monkeypatch):
    monkeypatch.chdir(REPO)
    rel = Path("tests") / "data" / "ulog-samples" / name
    got = render_text(analyze_log(rel), width=100)
    want = (GOLDEN / f"analyze_{Path(name).stem}.txt").read_text()
    assert got == want, "regenerate with: python tests/golden/regen.py (and review the diff)"


# --- CLI -----------------------------------------------------------------------------------------

runner = CliRunner()


@pytest.mark.parametrize("name", GOOD)
def test_cli_json_on_good_logs(ulog_samples, name):
    res = runner.invoke(app, ["analyze", str(ulog_samples / name), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["n_samples"] > 0 and doc["rms_xy_m"] > 0


def test_cli_table(ulog_samples):
    res = runner.invoke(app, ["analyze", str(ulog_samples / V116)])
    assert res.exit_code == 0
    assert "Static attitude error per hover segment" in res.stdout
    assert "OFFBOARD" in res.stdout


def test_cli_plots_and_html(ulog_samples, tmp_path):
    out, html = tmp_path / "plots", tmp_path / "report.html"
    res = runner.invoke(
        app, ["analyze", str(ulog_samples / V116), "--out", str(out), "--html", str(html)]
    )
    assert res.exit_code == 0, res.output
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == [
        "altitude.png",
        "attitude.png",
        "path_3d_xy.png",
        "rates.png",
        "speed_error.png",
        "thrust_motors.png",
        "tracking_error.png",
    ]
    for p in out.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    page = html.read_text()
    images = re.findall(r"src='data:image/png;base64,([A-Za-z0-9+/=]+)'", page)
    assert len(images) == 7
    assert base64.b64decode(images[0])[:4] == b"\x89PNG"
    assert not re.search(r"(src|href)=['\"](?!data:)", page)  # nothing loaded from outside
    assert "Tracking error" in page


def _one_error_line(res, path) -> str:
    """The CLI's stderr is one ``error:`` line naming the file (warnings may precede it)."""
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("error: ")]
    assert len(errors) == 1, res.stderr
    assert str(path) in errors[0] and "Traceback" not in res.output
    return errors[0]


@pytest.mark.parametrize(
    ("name", "code", "text"),
    [
        ("bad_input/not_a_ulog.ulg", NotAULogError.exit_code, "not a ULog"),
        ("bad_input/header_only_200_bytes.ulg", CorruptLogError.exit_code, "no data"),
        (BENCH, NoFlightError.exit_code, "never armed"),
        (APPENDED, NoFlightError.exit_code, "never armed"),
    ],
)
def test_cli_bad_input_one_line_and_exit_code(ulog_samples, name, code, text):
    path = ulog_samples / name
    res = runner.invoke(app, ["analyze", str(path)])
    assert res.exit_code == code
    assert text in _one_error_line(res, path)
    assert res.stdout == ""


@pytest.mark.parametrize(
    "name", ["bad_input/truncated_mid_message.ulg", "bad_input/garbage_bytes_injected.ulg"]
)
def test_cli_damaged_but_usable_prints_results_and_exits_5(ulog_samples, name):
    res = runner.invoke(app, ["analyze", str(ulog_samples / name), "--json"])
    assert res.exit_code == 5
    doc = json.loads(res.stdout)
    assert doc["attitude"]["n_samples"] > 0  # the valid part is analysed
    assert doc["warnings"] and all(str(ulog_samples / name) in w for w in doc["warnings"])
    assert "warning:" in res.stderr


def test_cli_missing_position_topic(synthetic_flight):
    path = synthetic_flight(omit=("vehicle_local_position",))
    res = runner.invoke(app, ["analyze", str(path)])
    assert res.exit_code == MissingTopicError.exit_code == 6
    assert "'vehicle_local_position' is missing" in _one_error_line(res, path)


def test_cli_never_airborne(synthetic_flight):
    path = synthetic_flight(airborne_s=None)
    res = runner.invoke(app, ["analyze", str(path)])
    assert res.exit_code == 7
    assert "no airborne segment" in _one_error_line(res, path)


def test_cli_bad_window(ulog_samples):
    res = runner.invoke(app, ["analyze", str(ulog_samples / V116), "--window", "50:20"])
    assert res.exit_code == 2 and "expected T0 < T1" in res.stderr
    res = runner.invoke(app, ["analyze", str(ulog_samples / V116), "--window", "500:600"])
    assert res.exit_code == 2 and "holds no local-position sample" in res.stderr


@pytest.mark.parametrize(
    ("name", "code", "text"),
    [
        ("bad_input/not_a_ulog.ulg", 4, "not a ULog"),
        ("bad_input/header_only_200_bytes.ulg", 5, "no data"),
        ("bad_input/truncated_mid_message.ulg", 5, "truncated"),
        ("bad_input/garbage_bytes_injected.ulg", 5, "corrupted"),
        (BENCH, 7, "never armed"),
        ("does_not_exist.ulg", 3, "no such file"),
    ],
)
def test_console_script_one_line_and_exit_code(ulog_samples, name, code, text):
    """End to end through main(): one line per problem naming the file, no traceback."""
    path = ulog_samples / name
    proc = subprocess.run(
        [sys.executable, "-c", "from quadtune.cli import main; main()", "analyze", str(path)],
        capture_output=True, text=True, timeout=scaled_s(120.0),
    )  # fmt: skip
    assert proc.returncode == code, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if text in ln]
    assert lines and all(str(path) in ln for ln in lines)
    for ln in proc.stderr.splitlines():
        assert ln.startswith(("error: ", "warning: ", "note: "))


def test_simulated_log_gives_simulate_metrics(tmp_path):
    """analyze --config --window on a simulate ULog reproduces metrics.json.

    The simulator's engineer owns the full round-trip test; this guards analyze's side of it.
    """
    cfg = REPO / "configs" / "thesis_circle.yaml"
    out = tmp_path / "sim"
    res = runner.invoke(
        app,
        ["simulate", str(cfg), "--out", str(out), "--no-plots", "--set", "simulation.duration_s=8"],
    )
    assert res.exit_code == 0, res.output
    metrics = json.loads((out / "metrics.json").read_text())
    (ulg,) = out.glob("*.ulg")
    t0, t1 = metrics["steady_window_s"]
    res = runner.invoke(
        app,
        ["analyze", str(ulg), "--config", str(cfg), "--set", "simulation.duration_s=8",
         "--window", f"{t0!r}:{t1!r}", "--json"],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["n_samples"] == metrics["n_samples"]
    # the required bound: 1e-6 relative where the same samples are used
    for key in ("rms_xy_m", "rms_z_m"):
        assert doc[key] == pytest.approx(metrics[key], rel=1e-6), key


def test_cli_config_errors_are_one_line(ulog_samples, tmp_path):
    log = ulog_samples / V116
    bad = tmp_path / "bad.yaml"
    bad.write_text("trajectroy:\n  shape: circle\n")
    res = runner.invoke(app, ["analyze", str(log), "--config", str(bad)])
    assert res.exit_code == 2
    (line,) = [ln for ln in res.stderr.splitlines() if ln.startswith("error: ")]
    assert str(bad) in line and "trajectroy" in line
    res = runner.invoke(app, ["analyze", str(log), "--set", "movement.z_ref_m=1"])
    assert res.exit_code == 2 and "need --config" in res.stderr


@pytest.fixture(scope="module")
def synthetic_path(tmp_path_factory) -> Path:
    from helpers.flights import write_synthetic_flight

    path = tmp_path_factory.mktemp("syn") / "s.ulg"
    return write_synthetic_flight(path, duration_s=12.0, airborne_s=(1.0, 11.0))


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(cut=st.floats(0.05, 1.0), flips=st.lists(st.integers(0, 10**9), max_size=12))
def test_property_analyze_damaged_files_never_crash(tmp_path, synthetic_path, cut, flips):
    """Analysis of any damaged file ends in a result or one QuadtuneError, never a traceback."""
    data = bytearray(synthetic_path.read_bytes())
    for f in flips:
        data[16 + f % (len(data) - 16)] = f % 256
    path = tmp_path / "damaged.ulg"
    path.write_bytes(bytes(data[: max(1, int(cut * len(data)))]))
    try:
        r = analyze_log(path)
    except QuadtuneError as exc:
        assert "\n" not in str(exc)
        return
    json.dumps(result_to_json(r), allow_nan=False)
    render_text(r)


def test_figures_show_what_they_claim(ulog_samples):
    from quadtune.plots.analyze import figures

    r = analyze_log(ulog_samples / V116)
    figs = figures(r)
    att = figs["attitude"]
    axes = att.get_axes()
    assert [a.get_ylabel() for a in axes] == ["roll [deg]", "pitch [deg]", "yaw [deg]"]
    # one static-error label per hover segment and axis, with the numbers of the result
    texts = [t.get_text() for a in axes for t in a.texts]
    assert len(texts) == 3 * len(r.hover) == 6
    roll = r.hover[1].static_error_deg[0]
    assert f"E = {roll.mean:+.3f} ± {roll.half_width:.3f}°" in texts
    path = figs["path_3d_xy"]
    assert len(path.get_axes()) == 2 and path.get_axes()[0].name == "3d"
    xy = path.get_axes()[1]
    assert {ln.get_label() for ln in xy.get_lines()} >= {"flown", "commanded"}
    err = figs["tracking_error"].get_axes()
    assert r.headline is not None
    label = f"RMS headline {r.headline.tracking.rms_xy_m:.3f} m"
    assert any(label == ln.get_label() for ln in err[0].get_lines())


def test_config_by_bundled_name_equals_the_path(ulog_samples, tmp_path, monkeypatch):
    """``--config thesis_circle`` (a bundled scenario) reads the same file as its path."""
    monkeypatch.chdir(tmp_path)
    log = ulog_samples / V116
    by_path = analyze_log(log, AnalyzeOptions(config=REPO / "configs" / "thesis_circle.yaml"))
    by_name = analyze_log(log, AnalyzeOptions(config=Path("thesis_circle")))
    a, b = by_name.tracking, by_path.tracking
    assert a.n_samples == b.n_samples > 0
    assert (a.rms_xy_m, a.rms_z_m, a.rms_speed_m_s) == (b.rms_xy_m, b.rms_z_m, b.rms_speed_m_s)
