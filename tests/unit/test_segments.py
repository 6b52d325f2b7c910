"""Armed, airborne, flight-mode and hover segmentation, on real and synthetic flights."""

from __future__ import annotations

import numpy as np
import pytest
from helpers.samples import BENCH, V18, V115, V116

from quadtune.core.errors import ConfigError, NoFlightError
from quadtune.ulog import segments as seg
from quadtune.ulog.reader import Series, load_flight


def test_state_is_held_until_the_next_message():
    s = Series(np.array([1.0, 2.0, 4.0]), np.array([0, 2, 1]), "test")
    got = seg.state_at(s, np.array([0.5, 1.0, 1.5, 2.0, 3.9, 4.0, 9.0]))
    assert got.tolist() == [-1, 0, 0, 2, 2, 1, 1]  # -1: before the first message, unknown


def test_runs():
    assert seg.runs(np.array([0, 1, 1, 0, 1], bool)) == [(1, 3), (4, 5)]
    assert seg.runs(np.zeros(3, bool)) == []


def test_flight_modes_of_the_sitl_log_match_the_readme(ulog_samples):
    log = load_flight(ulog_samples / V115)
    modes = [(iv.label, round(iv.t0_s, 1)) for iv in seg.mode_intervals(log)]
    # README: armed 14.9 s, TAKEOFF -> LOITER (21.3) -> RTL (22.1) -> landed 28.1 s
    assert modes[1:4] == [("AUTO_TAKEOFF", 14.9), ("AUTO_LOITER", 21.3), ("AUTO_RTL", 22.1)]
    armed = seg.armed_intervals(log)
    assert armed[0].t0_s == pytest.approx(14.94, abs=0.01)
    flying = seg.require_flight(log)
    assert flying[0].t1_s == pytest.approx(28.13, abs=0.01)


@pytest.mark.parametrize(
    ("name", "readme"),
    [(V116, [(7.2, 16.8), (19.4, 53.3)]), (V18, [(20.6, 59.6)])],
)
def test_hover_segments_lie_inside_the_readme_ones(ulog_samples, name, readme):
    """The README found these with speed only; ours also trim 1 s and check rate and thrust."""
    kept = [c for c in seg.hover_candidates(load_flight(ulog_samples / name)) if c.kept]
    assert len(kept) == len(readme)
    for c, (t0, t1) in zip(kept, readme, strict=True):
        # inside the README segment (0.2 s: one 10 Hz sample either side), most of it covered
        assert t0 - 0.2 <= c.t0_s and c.t1_s <= t1 + 0.2
        assert c.t1_s - c.t0_s >= 0.7 * (t1 - t0)
        assert c.stats["max_speed_m_s"] < 0.3


def test_never_armed_bench_log(ulog_samples):
    log = load_flight(ulog_samples / BENCH)
    with pytest.raises(NoFlightError, match="never armed") as exc:
        seg.require_flight(log)
    assert str(ulog_samples / BENCH) in str(exc.value) and exc.value.exit_code == 7


def test_armed_but_never_airborne(synthetic_flight):
    log = load_flight(synthetic_flight(airborne_s=None))
    with pytest.raises(NoFlightError, match="no airborne segment"):
        seg.require_flight(log)


def test_without_land_detector_armed_counts_as_airborne(synthetic_flight):
    log = load_flight(synthetic_flight(omit=("vehicle_land_detected",)))
    (iv,) = seg.require_flight(log)
    assert (iv.t0_s, iv.t1_s) == (1.0, 29.0)


def test_steady_synthetic_hover_is_kept_and_trimmed(synthetic_flight):
    log = load_flight(synthetic_flight())
    (c,) = seg.hover_candidates(log)
    # airborne 2..28 s (the last airborne position sample is 27.98 s), trimmed by 1 s each end
    assert c.kept and c.t0_s == pytest.approx(3.0) and c.t1_s == pytest.approx(26.98)
    assert c.stats["mean_thrust_norm"] == pytest.approx(-0.5, abs=1e-3)


def test_short_hover_is_rejected_with_the_reason(synthetic_flight):
    log = load_flight(synthetic_flight(airborne_s=(2.0, 7.0)))
    (c,) = seg.hover_candidates(log)
    assert not c.kept
    assert "needs 5 s" in c.reason and "trimming 1 s" in c.reason


def test_too_fast_is_a_near_miss_naming_speed(synthetic_flight):
    log = load_flight(synthetic_flight(velocity_ned_m_s=(0.4, 0.0, 0.0)))
    cands = seg.hover_candidates(log)
    assert cands and not any(c.kept for c in cands)
    assert "speed above 0.3 m/s in 100% of it" in cands[0].reason
    # looser thresholds accept it
    loose = seg.hover_candidates(log, seg.HoverThresholds(max_speed_m_s=0.5))
    assert [c.kept for c in loose] == [True]


def test_thresholds_are_validated():
    with pytest.raises(ConfigError, match="max_speed_m_s"):
        seg.HoverThresholds(max_speed_m_s=-1)


@pytest.mark.parametrize(
    ("text", "want"), [("20:50", (20.0, 50.0)), (" 1.5 : 2e1 ", (1.5, 20.0)), ("-1:3", (-1.0, 3.0))]
)
def test_parse_window(text, want):
    assert seg.parse_window(text) == want


@pytest.mark.parametrize("text", ["20", "a:b", "5:5", "9:3", "1:2:3"])
def test_parse_window_rejects(text):
    with pytest.raises(ConfigError, match="--window"):
        seg.parse_window(text)


def test_window_bypasses_detection(synthetic_flight):
    log = load_flight(synthetic_flight(velocity_ned_m_s=(0.4, 0.0, 0.0)))
    c = seg.window_candidate(log, 10.0, 12.0)
    assert c.kept and c.reason == "given by --window"
    assert c.stats["n_samples"] == 101  # 50 Hz, both ends inclusive
    with pytest.raises(ConfigError, match="holds no local-position sample") as exc:
        seg.window_candidate(log, 100.0, 120.0)
    assert exc.value.exit_code == 2  # the same code as analyze's


def test_window_bounds_compare_in_microseconds():
    t = np.array([0.1, 0.2, 0.30000000000000004])
    # 0.3 typed by a user selects the sample logged at 300000 us
    assert seg.in_window(t, (0.2, 0.3)).tolist() == [False, True, True]
