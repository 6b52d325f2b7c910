"""What ``analyze`` asks (:class:`AnalyzeOptions`) and what it finds (:class:`AnalysisResult`).

The numbers are :func:`quadtune.analysis.flight.analyze_flight`'s; the module docstring there
defines them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quadtune.analysis.flown import Flown, FlownOptions, Part, TrackingStats
from quadtune.analysis.truth import Truth
from quadtune.estimate.stats import MeanCI
from quadtune.ulog import segments as seg
from quadtune.ulog.battery import BatteryState
from quadtune.ulog.reader import FlightLog

__all__ = [
    "AnalyzeOptions",
    "AttitudeStats",
    "ModeSegment",
    "HoverResult",
    "TrackSeries",
    "AttitudeSeries",
    "AnalysisResult",
]


@dataclass(frozen=True)
class AnalyzeOptions:
    """What to compare against, over which time, with which hover criteria."""

    config: Path | None = None
    overrides: tuple[str, ...] = ()
    window_s: tuple[float, float] | None = None
    hover: seg.HoverThresholds = field(default_factory=seg.HoverThresholds)
    instances: Mapping[str, int] = field(default_factory=dict)
    flown: FlownOptions = field(default_factory=FlownOptions)


@dataclass(frozen=True)
class AttitudeStats:
    """Attitude error E = actual - setpoint per axis (roll, pitch, yaw) over kept samples [deg]."""

    n_samples: int
    mean_deg: tuple[float, float, float]
    rms_deg: tuple[float, float, float]
    max_deg: tuple[float, float, float]


@dataclass(frozen=True)
class ModeSegment:
    """One flight-mode interval and the errors over its kept samples."""

    mode: str
    t0_s: float
    t1_s: float
    tracking: TrackingStats
    attitude: AttitudeStats | None


@dataclass(frozen=True)
class HoverResult:
    """A hover segment and its static attitude error (E = actual - setpoint) per axis [deg]."""

    t0_s: float
    t1_s: float
    source: str  # "detected" or "window"
    reason: str
    n_samples: int
    static_error_deg: tuple[MeanCI, MeanCI, MeanCI] | None


@dataclass(frozen=True)
class TrackSeries:
    """Per local-position sample: position, reference position and errors (NaN if unkept)."""

    t_s: np.ndarray
    pos_ned_m: np.ndarray
    ref_pos_ned_m: np.ndarray
    err_xy_m: np.ndarray
    err_z_m: np.ndarray
    kept: np.ndarray
    err_speed_m_s: np.ndarray | None = None


@dataclass(frozen=True)
class AttitudeSeries:
    """Per attitude sample: Euler setpoint and actual (N, 3) [rad], error, kept mask."""

    t_s: np.ndarray
    euler_sp_rad: np.ndarray
    euler_rad: np.ndarray
    err_rad: np.ndarray
    kept: np.ndarray


@dataclass(frozen=True)
class AnalysisResult:
    """Everything ``analyze`` reports, plus the series its plots draw."""

    log: FlightLog
    reference: str  # "px4_setpoint" or "config"
    reference_source: str | None
    window_s: tuple[float, float] | None
    flight: tuple[seg.Interval, ...]
    tracking: TrackingStats
    attitude: AttitudeStats | None
    segments: tuple[ModeSegment, ...]
    hover: tuple[HoverResult, ...]
    candidates: tuple[seg.HoverCandidate, ...]
    track: TrackSeries
    att: AttitudeSeries | None
    commanded_path_ned_m: np.ndarray | None
    warnings: tuple[str, ...]
    headline: Part | None = None
    flown: Flown | None = None
    requested_window_s: tuple[float, float] | None = None
    config_yaml: str | None = None
    #: A hover was asked for (no config, a --window or own hover thresholds): the rejected
    #: hover candidates are worth showing.
    hover_asked: bool = True
    battery: BatteryState | None = None
    #: The headline by a simulator's true position (:mod:`quadtune.analysis.truth`).
    truth: Truth | None = None

    @property
    def damaged(self) -> bool:
        """The file was truncated or corrupt; results cover only its valid part."""
        return self.log.truncated or self.log.corrupt
