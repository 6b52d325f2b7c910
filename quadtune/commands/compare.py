"""``quadtune analyze A --compare B``: the headline metrics of two flights and their deltas."""

from __future__ import annotations

import math
from dataclasses import dataclass

from quadtune.commands.analyze import AnalysisResult
from quadtune.commands.flown import TrackingStats

__all__ = ["METRICS", "DeltaRow", "Comparison", "compare_results"]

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


def _headline(r: AnalysisResult) -> tuple[str, TrackingStats]:
    if r.headline is None:
        return "all", r.tracking
    return r.headline.name, r.headline.tracking


def compare_results(a: AnalysisResult, b: AnalysisResult) -> Comparison:
    """Deltas of the headline metrics (steady part, or the tracking modes), B - A."""
    pa, sa = _headline(a)
    pb, sb = _headline(b)
    rows = []
    for key, label, attr in METRICS:
        x, y = float(getattr(sa, attr)), float(getattr(sb, attr))
        signed = key == "mean_xy_m"  # a ratio of signed means near zero says nothing
        rel = (y - x) / x if math.isfinite(x) and x != 0 and not signed else math.nan
        rows.append(DeltaRow(key, label, x, y, y - x, rel))
    return Comparison(a, b, pa, pb, tuple(rows))
