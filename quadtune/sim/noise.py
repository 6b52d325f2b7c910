"""The noise of a run, drawn up front from one seeded generator in a fixed order: position and
velocity, body rates, attitude angle, gusts. Sources that are switched off draw nothing, so
they cost nothing and leave the others' draws unchanged. Every loop flies the same draws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadtune.core.params import Scenario


@dataclass(frozen=True)
class Noise:
    """The pre-drawn noise of a run (None where a source is off)."""

    pos: np.ndarray | None  # (n, 6): position (m) and velocity (m/s)
    att: np.ndarray | None  # (n, 7): 4 zero columns, body rates (rad/s)
    angle: np.ndarray | None  # (n, 3): small rotation (rad)
    kicks: np.ndarray | None  # (n, 3): gust increments (m/s), one per control period
    gust_decay: float  # the gusts' decay per control period


def sensor_samples(duration_s: float, rate_hz: float, n_steps: int) -> int:
    """Samples a sensor takes: one per period, at most one per integration step."""
    return int(min(duration_s * rate_hz, n_steps)) + 2


def draw_noise(s: Scenario, n_steps: int, ctrl_every: int) -> Noise:
    """The noise of the run ``s`` with n_steps integration steps, control every ctrl_every."""
    sim, ps, at = s.simulation, s.sensors.position, s.sensors.attitude
    rng = np.random.default_rng(sim.seed)
    n_pos = sensor_samples(sim.duration_s, ps.rate_hz, n_steps)
    n_att = sensor_samples(sim.duration_s, at.rate_hz, n_steps)
    pos_std = (ps.pos_noise_std_m,) * 3 + (ps.vel_noise_std_m_s,) * 3
    pos = _noise(rng, n_pos, pos_std)
    rate = math.radians(at.rate_noise_std_deg_s)
    att = _noise(rng, n_att, (0.0,) * 4 + (rate,) * 3)
    angle = _noise(rng, n_att, (math.radians(at.angle_noise_std_deg),) * 3)
    w = s.disturbances.wind
    decay = math.exp(-ctrl_every * sim.dt_s / w.gust_tau_s)
    scale = w.gust_std_m_s * math.sqrt(1.0 - decay**2)
    n_ctrl = n_steps // ctrl_every + 1
    kicks = rng.standard_normal((n_ctrl + 1, 3)) * scale if w.gust_std_m_s > 0 else None
    return Noise(pos, att, angle, kicks, decay)


def _noise(rng: np.random.Generator, n: int, stds: tuple[float, ...]) -> np.ndarray | None:
    if not any(stds):
        return None
    return rng.standard_normal((n, len(stds))) * np.array(stds)
