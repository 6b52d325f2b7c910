"""``quadtune analyze A --compare B``: the headline metrics of two flights and their deltas."""

from __future__ import annotations

from quadtune.analysis.compare import Comparison, delta_rows, headline_stats
from quadtune.analysis.result import AnalysisResult

__all__ = ["compare_results"]


def compare_results(a: AnalysisResult, b: AnalysisResult) -> Comparison:
    """Deltas of the headline metrics (steady part, or the tracking modes), B - A."""
    pa, sa = headline_stats(a)
    pb, sb = headline_stats(b)
    return Comparison(a, b, pa, pb, delta_rows(sa, sb))
