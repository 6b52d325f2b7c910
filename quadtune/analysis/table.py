"""The many-log table of ``analyze``: one row per log (per constant-reference stretch when a log
has several) and per mode segment, from each log's :class:`AnalysisResult`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from quadtune.analysis.flown import TrackingStats
from quadtune.analysis.result import AnalysisResult
from quadtune.analysis.tracked import Stretch

__all__ = ["COLUMNS", "result_rows"]

#: The table's columns, in order (docs/commands/analyze.md: "Many logs").
COLUMNS = (
    "file",
    "is_segment",
    "segment",
    "t0_s",
    "t1_s",
    "n_samples",
    "rms_xy_m",
    "max_xy_m",
    "mean_xy_m",
    "rms_z_m",
    "max_z_m",
    "rms_speed_m_s",
    "max_speed_m_s",
    "laps",
    "stretch",
    "v_ref_m_s",
    "parameters",
    "px4_version",
    "duration_s",
    "damaged",
    "error",
)


def _stats_row(s: TrackingStats) -> dict[str, Any]:
    return {
        "n_samples": s.n_samples,
        "rms_xy_m": s.rms_xy_m,
        "max_xy_m": s.max_xy_m,
        "mean_xy_m": s.mean_xy_m,
        "rms_z_m": s.rms_z_m,
        "max_z_m": s.max_z_m,
        "rms_speed_m_s": s.rms_speed_m_s,
        "max_speed_m_s": s.max_speed_m_s,
    }


def _params(params: Mapping[str, float]) -> str | None:
    return " ".join(f"{k}={v:g}" for k, v in params.items()) or None


def _stretch_row(head: dict[str, Any], s: Stretch, stats: TrackingStats) -> dict[str, Any]:
    return {
        **head, "segment": f"stretch {s.index}", "t0_s": s.t0_s, "t1_s": s.t1_s,
        "stretch": s.index, "v_ref_m_s": s.v_ref_m_s, "parameters": _params(s.parameters),
        **_stats_row(stats),
    }  # fmt: skip


def result_rows(path: Path, r: AnalysisResult) -> list[dict[str, Any]]:
    common = {
        "file": str(path),
        "px4_version": r.log.px4_version,
        "duration_s": r.log.duration_s,
        "damaged": r.damaged,
    }
    h = r.headline
    laps = sum(1 for lap in r.flown.laps if lap.complete) if r.flown is not None else 0
    head: dict[str, Any] = {**common, "is_segment": False, "laps": laps, "error": None}
    stretches = r.flown.stretches if r.flown is not None else ()
    if len(stretches) > 1:  # one row per constant-reference stretch
        rows = [_stretch_row(head, p.stretch, p.tracking) for p in stretches]
    elif h is None:
        head.update(segment=None, t0_s=math.nan, t1_s=math.nan, **_stats_row(r.tracking))
        rows = [head]
    else:
        head.update(segment=h.name, t0_s=h.t0_s, t1_s=h.t1_s, **_stats_row(h.tracking))
        if stretches:
            one = stretches[0].stretch
            head.update(
                stretch=one.index, v_ref_m_s=one.v_ref_m_s, parameters=_params(one.parameters)
            )
        rows = [head]
    for s in r.segments:
        rows.append(
            {**common, "is_segment": True, "segment": s.mode, "t0_s": s.t0_s, "t1_s": s.t1_s,
             "laps": None, "error": None, **_stats_row(s.tracking)}
        )  # fmt: skip
    return rows
