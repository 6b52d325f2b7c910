"""EKF2's error, as PX4 SITL with SIH shows it: the estimate wanders around the truth.

Measured on PX4 SITL (SIH, run-sih's default EKF2 with range-finder height, a70a5583931d) in
four scripted flights (tests/helpers/scripted_flight.py: OFFBOARD take-off to 1 m, hover,
off-board loss and resumption, AUTO_LAND; about 20 s armed), LOCAL_POSITION_NED against SIH's
HIL_STATE_QUATERNION, frames aligned on the ground before arming:
- on the ground the error stays within about 0.02 m;
- at take-off the horizontal estimate jumps to an offset of 0.13-0.24 m, which then holds for
  the flight (horizontal RMS of the error while armed 0.157, 0.203, 0.249, 0.255 m);
- around that offset it wanders: horizontal RMS 0.067-0.086 m, vertical 0.068-0.089 m;
- the velocity estimate's error (LOCAL_POSITION_NED against the truth's cm/s): about 0.03 m/s
  on the ground, 0.10 m/s horizontal RMS in a hover and 0.166-0.172 m/s over the whole flight
  (0.099-0.103 m/s vertical; two flights), take-off and landing included;
- the vertical error's RMS while armed varies more between flights than the horizontal one:
  0.068-0.156 m over later flights (the upper end on a loaded machine), so the vertical offset
  and wander are set for about 0.09 m, the middle of that spread;
- ESTIMATOR_STATUS reports ``pos_horiz_accuracy`` 0.30 m and ``pos_vert_accuracy`` about
  0.16 m throughout the flight.

:class:`Estimator` models that as, per axis, a take-off offset (horizontal: ``takeoff_offset_m``
in a random direction, vertical: normal with ``vert_offset_m``), reached with time constant
``offset_tau_s`` after each take-off, plus a first-order Gauss-Markov wander (standard deviation
``*_wander_m`` in the air, ``ground_wander_m`` landed; correlation time ``wander_tau_s``) and
white noise; the velocity error is a faster Gauss-Markov process (``vel_wander_m_s`` per
horizontal axis and ``vert_vel_wander_m_s`` in the air, ``ground_vel_m_s`` landed,
``vel_tau_s``). It is seeded, so a run is
reproducible; :data:`IDEAL` is an estimate equal to the truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class EstimatorModel:
    """Magnitudes of the estimate's error (m, m/s, s) and the accuracy it reports (m)."""

    takeoff_offset_m: float = 0.20
    vert_offset_m: float = 0.07
    offset_tau_s: float = 1.0
    horiz_wander_m: float = 0.055
    vert_wander_m: float = 0.10
    ground_wander_m: float = 0.012
    wander_tau_s: float = 2.0
    pos_noise_m: float = 0.003
    vel_wander_m_s: float = 0.115  # per horizontal axis
    vert_vel_wander_m_s: float = 0.085
    ground_vel_m_s: float = 0.02
    vel_tau_s: float = 0.5
    horiz_accuracy_m: float = 0.30  # ESTIMATOR_STATUS.pos_horiz_accuracy, eph
    vert_accuracy_m: float = 0.16  # pos_vert_accuracy, epv
    vel_accuracy_m_s: float = 0.05  # evh, evv

    @property
    def ideal(self) -> bool:
        return not any(
            (self.takeoff_offset_m, self.vert_offset_m, self.horiz_wander_m, self.vert_wander_m,
             self.ground_wander_m, self.pos_noise_m, self.vel_wander_m_s, self.vert_vel_wander_m_s,
             self.ground_vel_m_s)
        )  # fmt: skip


#: run-sih's default EKF2 on SIH (the measurements above).
SIH_EKF2 = EstimatorModel()
#: The estimate is the truth (the stand-in before it had an estimator); reports 1 mm / 1 cm/s.
IDEAL = EstimatorModel(
    takeoff_offset_m=0.0, vert_offset_m=0.0, horiz_wander_m=0.0, vert_wander_m=0.0,
    ground_wander_m=0.0, pos_noise_m=0.0, vel_wander_m_s=0.0, vert_vel_wander_m_s=0.0,
    ground_vel_m_s=0.0,
    horiz_accuracy_m=0.001,
    vert_accuracy_m=0.001, vel_accuracy_m_s=0.01,
)  # fmt: skip
MODELS = {"ekf2": SIH_EKF2, "ideal": IDEAL}


class Estimator:
    """The estimate of position and velocity from the truth, one step of ``dt_s`` at a time."""

    def __init__(self, model: EstimatorModel, dt_s: float, seed: int = 0) -> None:
        self.m, self.dt_s = model, dt_s
        self.rng = np.random.default_rng(seed)
        self.offset = np.zeros(3)
        self.offset_target = np.zeros(3)
        self.wander = np.zeros(3)
        self.vel_err = np.zeros(3)
        self._landed = True
        self._a_off = 1.0 - math.exp(-dt_s / model.offset_tau_s)
        self._a_pos = math.exp(-dt_s / model.wander_tau_s)
        self._a_vel = math.exp(-dt_s / model.vel_tau_s)

    @property
    def pos_err(self) -> np.ndarray:
        """The slowly varying part of the position error (offset + wander), NED m."""
        return self.offset + self.wander

    def _sigma(self, landed: bool) -> np.ndarray:
        m = self.m
        if landed:
            return np.full(3, m.ground_wander_m)
        return np.array([m.horiz_wander_m, m.horiz_wander_m, m.vert_wander_m])

    def _vel_sigma(self, landed: bool) -> np.ndarray:
        m = self.m
        if landed:
            return np.full(3, m.ground_vel_m_s)
        return np.array([m.vel_wander_m_s, m.vel_wander_m_s, m.vert_vel_wander_m_s])

    def _takeoff(self) -> None:
        angle = self.rng.uniform(0.0, 2.0 * math.pi)
        r = self.m.takeoff_offset_m
        dz = self.m.vert_offset_m * self.rng.standard_normal()
        self.offset_target = np.array([r * math.cos(angle), r * math.sin(angle), dz])

    def step(self, landed: bool) -> None:
        """Advance the error processes by one step (in the air or landed)."""
        if self.m.ideal:
            return
        if self._landed and not landed:
            self._takeoff()
        self._landed = landed
        self.offset += self._a_off * (self.offset_target - self.offset)
        a, b = self._a_pos, self._a_vel
        w = self.rng.standard_normal(6)
        self.wander = a * self.wander + math.sqrt(1.0 - a * a) * self._sigma(landed) * w[:3]
        self.vel_err = b * self.vel_err + math.sqrt(1.0 - b * b) * self._vel_sigma(landed) * w[3:]

    def position(self, truth_ned_m: np.ndarray) -> np.ndarray:
        """The estimated position for the true one (NED, m)."""
        if self.m.ideal:
            return truth_ned_m.copy()
        return truth_ned_m + self.pos_err + self.m.pos_noise_m * self.rng.standard_normal(3)

    def velocity(self, truth_ned_m_s: np.ndarray) -> np.ndarray:
        """The estimated velocity for the true one (NED, m/s)."""
        return truth_ned_m_s + self.vel_err if not self.m.ideal else truth_ned_m_s.copy()
