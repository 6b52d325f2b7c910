"""Two analysed flights side by side: their headline metrics and the deltas B - A.

``quadtune analyze A --compare B`` shows them (:func:`compare_results`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from quadtune.analysis.flown import TrackingStats
from quadtune.analysis.result import AnalysisResult

__all__ = ["METRICS", "DeltaRow", "Comparison", "headline_stats", "delta_rows", "compare_results"]

#: (key, label, TrackingStats attribute) of the compared metrics.
METRICS = (
    ("rms_xy_m", "RMS xy / cross-track [m]", "rms_xy_m"),
    ("max_xy_m", "max xy / cross-track [m]", "max_xy_m"),
    ("mean_xy_m", "mean cross-track [m]", "mean_xy_m"),
    ("rms_z_m", "RMS z / altitude [m]", "rms_z_m"),
    ("max_z_m", "max z / altitude [m]", "max_z_m"),
    ("rms_speed_m_s", "RMS speed [m/s]", "rms_speed_m_s"),
    ("n_samples", "samples", "n_samples"),
)


@dataclass(frozen=True)
class DeltaRow:
    """One metric: A, B, B - A and (B - A) / A (NaN when A is 0 or missing, and for the signed
    mean cross-track)."""

    key: str
    label: str
    a: float
    b: float
    delta: float
    relative: float


@dataclass(frozen=True)
class Comparison:
    """Two analysed flights (A the main log, B the ``--compare`` one) and their metric deltas."""

    a: AnalysisResult
    b: AnalysisResult
    part_a: str
    part_b: str
    rows: tuple[DeltaRow, ...]


def headline_stats(r: AnalysisResult) -> tuple[str, TrackingStats]:
    """The part a flight's headline covers and its metrics (all kept samples without one)."""
    if r.headline is None:
        return "all", r.tracking
    return r.headline.name, r.headline.tracking


def delta_rows(a: TrackingStats, b: TrackingStats) -> tuple[DeltaRow, ...]:
    """Each of :data:`METRICS` for A and B, B - A and (B - A) / A."""
    rows = []
    for key, label, attr in METRICS:
        x, y = float(getattr(a, attr)), float(getattr(b, attr))
        signed = key == "mean_xy_m"  # a ratio of signed means near zero says nothing
        rel = (y - x) / x if math.isfinite(x) and x != 0 and not signed else math.nan
        rows.append(DeltaRow(key, label, x, y, y - x, rel))
    return tuple(rows)


def compare_results(a: AnalysisResult, b: AnalysisResult) -> Comparison:
    """Deltas of the headline metrics (steady part, or the tracking modes), B - A."""
    pa, sa = headline_stats(a)
    pb, sb = headline_stats(b)
    return Comparison(a, b, pa, pb, delta_rows(sa, sb))
