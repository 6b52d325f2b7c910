"""Hover detection on the real v1.16 hover: spikes shorter than ``max_spike_s`` do not end it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from quadtune.ulog import segments as seg
from quadtune.ulog.reader import FlightLog, Series, load_flight

V116 = "px4v1.16_real_quad_offboard_hover_gps_interference.ulg"
#: Inside the log's long hover (steady 19.45-53.25 s): one 10 Hz position sample each.
SPIKES_S = (24.0, 29.0, 34.0, 39.0, 44.0, 49.0)


@pytest.fixture(scope="module")
def v116(ulog_samples) -> FlightLog:
    return load_flight(ulog_samples / V116)


def _with_speed_spikes(log: FlightLog, times_s, speed_m_s: float = 0.45) -> FlightLog:
    """The log with single-sample velocity glitches (as a GPS glitch gives) at ``times_s``."""
    v = log.vel_ned_m_s
    values = v.values.copy()
    for t in times_s:
        i = int(np.argmin(np.abs(v.t_s - t)))
        values[i] = (speed_m_s, 0.0, 0.0)
    return dataclasses.replace(log, vel_ned_m_s=Series(v.t_s, values, v.source))


def _long(cands, pieces_only=False):
    """The candidates inside the long hover (``pieces_only``: steady runs, no near misses)."""
    inside = [c for c in cands if c.t0_s > 17.0 and c.t1_s < 56.0]
    return [c for c in inside if c.reason.startswith("steady")] if pieces_only else inside


def test_the_real_hover_is_one_candidate_of_over_30_s(v116):
    kept = [c for c in seg.hover_candidates(v116) if c.kept]
    long = max(kept, key=lambda c: c.duration_s)
    assert long.steady_s == pytest.approx((19.45, 53.25), abs=0.01)
    assert long.duration_s > 31.0
    # the two body-rate samples over 20 deg/s at 53.15-53.25 s are a spike: the run goes on
    # until the speed rises for good
    assert long.ended_by == "speed above 0.3 m/s for 2.2 s from 53.35 s"


def test_spikes_cut_the_hover_into_seven_pieces_without_debouncing(v116):
    log = _with_speed_spikes(v116, SPIKES_S)
    cands = seg.hover_candidates(log, seg.HoverThresholds(max_spike_s=0.0))
    pieces = _long(cands, pieces_only=True)
    assert len(pieces) == 7
    # each piece names the spike that ended it; every piece's times mean the same
    for piece, t in zip(pieces, SPIKES_S, strict=False):
        assert piece.ended_by.startswith("speed above 0.3 m/s for 0.1 s from")
        assert float(piece.ended_by.split("from ")[1].split(" s")[0]) == pytest.approx(t, abs=0.06)
    for c in pieces:
        s0, s1 = c.steady_s
        assert (c.t0_s, c.t1_s) == pytest.approx((s0 + 1.0, s1 - 1.0))
    # none lasts 5 s after trimming, so the whole hover is only a near miss
    (near,) = [c for c in _long(cands) if c not in pieces]
    assert not near.kept and "speed above 0.3 m/s in" in near.reason


def test_debounced_the_spiked_hover_is_whole_again(v116):
    log = _with_speed_spikes(v116, SPIKES_S)
    (c,) = _long(seg.hover_candidates(log))
    assert c.kept and c.steady_s == pytest.approx((19.45, 53.25), abs=0.01)
    assert c.stats["max_speed_m_s"] == pytest.approx(0.45)  # the spikes stay in the window
    assert isinstance(c.stats["n_samples"], int)


def test_a_failure_lasting_max_spike_ends_the_hover(v116):
    # five consecutive 10 Hz samples: 0.5 s from the first failing to the next passing one
    t = v116.vel_ned_m_s.t_s
    i = int(np.argmin(np.abs(t - 36.0)))
    log = _with_speed_spikes(v116, t[i : i + 5])
    pieces = _long(seg.hover_candidates(log))
    assert len(pieces) == 2 and "for 0.5 s from" in pieces[0].ended_by


def test_a_flickering_run_is_not_steady(v116):
    # a glitch every 0.5 s: each one a spike, together 20 % of the run (more than 10 %)
    log = _with_speed_spikes(v116, np.arange(20.0, 53.0, 0.5))
    (c,) = _long(seg.hover_candidates(log))
    assert not c.kept and "spikes" in c.reason and "more than 10%" in c.reason
