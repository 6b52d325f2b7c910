"""EKF2's error, as PX4 SITL with SIH shows it: the estimate wanders around the truth.

Measured on PX4 SITL (SIH, run-sih's default EKF2 with range-finder height, a70a5583931d), a
scripted OFFBOARD take-off, 6 s hover at 1 m and AUTO_LAND, LOCAL_POSITION_NED against SIH's
HIL_STATE_QUATERNION: in the air the horizontal error wanders about 0.1 m per axis over a few
seconds (horizontal RMS 0.14-0.22 m over three flights), the vertical about 0.1 m; on the
ground both stay near 0.02 m. ESTIMATOR_STATUS reports ``pos_horiz_accuracy`` 0.30 m and
``pos_vert_accuracy`` about 0.16 m throughout the flight.

:class:`Estimator` models each axis's position error as a first-order Gauss-Markov process
(standard deviation ``*_wander_m``, correlation time ``wander_tau_s``; the on-ground values
while landed) plus white noise, and the velocity error as a faster Gauss-Markov process. It is
seeded, so a run is reproducible; :data:`IDEAL` is an estimate equal to the truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class EstimatorModel:
    """Magnitudes of the estimate's error (m, m/s, s) and the accuracy it reports (m)."""

    horiz_wander_m: float = 0.12
    vert_wander_m: float = 0.08
    ground_wander_m: float = 0.015
    wander_tau_s: float = 3.0
    pos_noise_m: float = 0.004
    vel_wander_m_s: float = 0.03
    vel_tau_s: float = 0.3
    horiz_accuracy_m: float = 0.30  # ESTIMATOR_STATUS.pos_horiz_accuracy, eph
    vert_accuracy_m: float = 0.16  # pos_vert_accuracy, epv
    vel_accuracy_m_s: float = 0.05  # evh, evv

    @property
    def ideal(self) -> bool:
        return self.horiz_wander_m == self.vert_wander_m == self.pos_noise_m == 0.0 and (
            self.vel_wander_m_s == 0.0
        )


#: run-sih's default EKF2 on SIH (the measurements above).
SIH_EKF2 = EstimatorModel()
#: The estimate is the truth (the stand-in before it had an estimator); reports 1 mm / 1 cm/s.
IDEAL = EstimatorModel(0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.001, 0.001, 0.01)
MODELS = {"ekf2": SIH_EKF2, "ideal": IDEAL}


class Estimator:
    """The estimate of position and velocity from the truth, one step of ``dt_s`` at a time."""

    def __init__(self, model: EstimatorModel, dt_s: float, seed: int = 0) -> None:
        self.m, self.dt_s = model, dt_s
        self.rng = np.random.default_rng(seed)
        self.pos_err = np.zeros(3)
        self.vel_err = np.zeros(3)
        self._a_pos = math.exp(-dt_s / model.wander_tau_s)
        self._a_vel = math.exp(-dt_s / model.vel_tau_s)

    def _sigma(self, landed: bool) -> np.ndarray:
        m = self.m
        if landed:
            return np.full(3, min(m.ground_wander_m, m.horiz_wander_m, m.vert_wander_m))
        return np.array([m.horiz_wander_m, m.horiz_wander_m, m.vert_wander_m])

    def step(self, landed: bool) -> None:
        """Advance the error processes by one step (in the air or landed)."""
        if self.m.ideal:
            return
        a, b = self._a_pos, self._a_vel
        w = self.rng.standard_normal(6)
        self.pos_err = a * self.pos_err + math.sqrt(1.0 - a * a) * self._sigma(landed) * w[:3]
        self.vel_err = b * self.vel_err + math.sqrt(1.0 - b * b) * self.m.vel_wander_m_s * w[3:]

    def position(self, truth_ned_m: np.ndarray) -> np.ndarray:
        """The estimated position for the true one (NED, m)."""
        if self.m.ideal:
            return truth_ned_m.copy()
        return truth_ned_m + self.pos_err + self.m.pos_noise_m * self.rng.standard_normal(3)

    def velocity(self, truth_ned_m_s: np.ndarray) -> np.ndarray:
        """The estimated velocity for the true one (NED, m/s)."""
        return truth_ned_m_s + self.vel_err if not self.m.ideal else truth_ned_m_s.copy()
