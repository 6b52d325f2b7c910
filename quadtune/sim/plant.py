"""Plant models (docs/control-law.md section 1) with a fixed-step RK4 integrator.

- :class:`RigidBody`: NED/FRD, quaternion attitude, Euler's equations ``I w' = tau - w x I w``,
  per-motor first-order lag with saturation, centre-of-mass offset torque, wind drag.
- :class:`ThesisModel`: the thesis's equations exactly as printed, in its z-up frame (NWU/FLU,
  see :mod:`quadtune.core.frames`), with Euler angles whose rates stand in for body rates.
- :class:`IdealInnerLoop`: a point mass flying the position law's commanded acceleration
  exactly, evaluated inside the integrator: the setting in which the closed-form transients
  must hold to integrator accuracy.

Each model exposes ``rhs(t, x, u)`` (checked public wrapper) around a private fast path on plain
lists, and converts its state to the common :class:`VehicleState` only at the boundary.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from quadtune.core import frames
from quadtune.core.mixer import ROTOR_CCW, com_torque_frd_nm, rotor_positions_frd_m
from quadtune.core.params import G_M_S2, Scenario
from quadtune.sim import plant_kernels as kernels

Vec3 = tuple[float, float, float]


def true_mass_kg(scenario: Scenario) -> float:
    """The plant's mass (kg): ``vehicle.mass_kg`` times ``1 + disturbances.mass_error_frac``."""
    return scenario.vehicle.mass_kg * (1.0 + scenario.disturbances.mass_error_frac)


@dataclass(frozen=True)
class VehicleState:
    """The common, model-independent state (NED/FRD, SI)."""

    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    q_ned_frd: tuple[float, float, float, float]
    omega_frd_rad_s: Vec3
    motor_thrust_n: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)


Quat = tuple[float, float, float, float]


def rigid_parts(v: Sequence[float]) -> tuple[Vec3, Vec3, Quat, Vec3]:
    """(pos_ned_m, vel_ned_m_s, q_ned_frd, omega_frd_rad_s) of a flat rigid-body state.

    The flat state is [pos(3), vel(3), q(4), omega(3), motor thrust(4)], as the kernels'; plain
    indexing, since the loop calls this every step.
    """
    return (v[0], v[1], v[2]), (v[3], v[4], v[5]), (v[6], v[7], v[8], v[9]), (v[10], v[11], v[12])


def _vec3(a: Sequence[float] | np.ndarray) -> Vec3:
    return (float(a[0]), float(a[1]), float(a[2]))


def rk4_step(
    rhs: Callable[[float, list[float]], list[float]], t: float, x: list[float], h: float
) -> list[float]:
    """One classical Runge-Kutta step of size h."""
    k1 = rhs(t, x)
    x2 = [a + 0.5 * h * b for a, b in zip(x, k1, strict=True)]
    k2 = rhs(t + 0.5 * h, x2)
    x3 = [a + 0.5 * h * b for a, b in zip(x, k2, strict=True)]
    k3 = rhs(t + 0.5 * h, x3)
    x4 = [a + h * b for a, b in zip(x, k3, strict=True)]
    k4 = rhs(t + h, x4)
    return [
        a + h / 6.0 * (b + 2 * c + 2 * d + e)
        for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)
    ]


class RigidBody:
    """Quaternion rigid body with four lagged, saturating motors (NED/FRD).

    The equations are in :func:`quadtune.sim.plant_kernels.rigid_rhs` (compiled by numba);
    this class holds the parameters and converts states at the boundary.
    """

    def __init__(self, scenario: Scenario) -> None:
        v = scenario.vehicle
        self.f_max = v.motor_max_thrust_n
        pos = rotor_positions_frd_m(v)
        km = [v.moment_coeff_m if ccw else -v.moment_coeff_m for ccw in ROTOR_CCW]
        self.com = scenario.disturbances.com_offset_frd_m
        wind = scenario.disturbances.wind
        p = np.zeros(1, kernels.RIGID_BODY)
        p["mass_kg"] = true_mass_kg(scenario)
        p["inertia_kg_m2"] = v.inertia_kg_m2
        p["motor_tau_s"] = v.motor_time_constant_s
        p["rotor_x_frd_m"], p["rotor_y_frd_m"] = pos[:, 0], pos[:, 1]
        p["yaw_moment_m"] = km
        p["com_offset_frd_m"] = self.com
        p["drag_n_s_m"] = wind.drag_coeff_n_s_m
        p["wind_ned_m_s"] = wind.mean_ned_m_s
        p["g_m_s2"] = G_M_S2
        self.params = p  # one RIGID_BODY record
        self._cmd = np.zeros(4)
        kernels.warm_up()

    def initial(self, s: VehicleState) -> np.ndarray:
        """Flat state from a VehicleState."""
        return np.array(
            [*s.pos_ned_m, *s.vel_ned_m_s, *s.q_ned_frd, *s.omega_frd_rad_s, *s.motor_thrust_n],
            dtype=float,
        )

    def state(self, x: Sequence[float]) -> VehicleState:
        """VehicleState from the flat state."""
        v = [float(a) for a in x]
        return VehicleState(*rigid_parts(v), (v[13], v[14], v[15], v[16]))

    def disturbance_torque_frd_nm(self, thrust_n: float) -> Vec3:
        """Torque about the CoM of the thrust, for a CoM offset r (FRD): (r_y T, -r_x T, 0)."""
        return com_torque_frd_nm(self.com, thrust_n)

    def set_wind(self, wind_ned_m_s: Sequence[float] | np.ndarray) -> None:
        """The air's velocity (NED, m/s) the drag acts against, until the next call."""
        self.params["wind_ned_m_s"] = wind_ned_m_s

    def step(self, t: float, x: np.ndarray, motor_cmd_n: Sequence[float], h: float) -> np.ndarray:
        """Advance by h with the commands (N, clipped to [0, F_max]) held."""
        c = self._cmd
        f = self.f_max
        for i in range(4):
            v = motor_cmd_n[i]
            c[i] = 0.0 if v < 0.0 else (f if v > f else v)
        return kernels.rigid_rk4(x, c, self.params, h)


class ThesisModel:
    """The thesis's model (thesis 1.1.1), printed in a z-up NWU world with a FLU body.

    State: position, velocity (NWU), Euler angles and their rates (FLU-in-NWU). Inputs: total
    thrust u (N) and torques (u_x, u_y, u_z) in FLU, applied directly (no motor dynamics).
    """

    def __init__(self, scenario: Scenario) -> None:
        v = scenario.vehicle
        self.m = true_mass_kg(scenario)
        self.ixx, self.iyy, self.izz = v.inertia_kg_m2
        com = scenario.disturbances.com_offset_frd_m
        self.com_frd = com
        p = np.zeros(1, kernels.THESIS_BODY)
        p["mass_kg"], p["inertia_kg_m2"], p["g_m_s2"] = self.m, v.inertia_kg_m2, G_M_S2
        self.params = p  # one THESIS_BODY record
        self.u = np.zeros(4)  # u_x, u_y, u_z (FLU) and thrust, zero-order hold

    def initial(self, s: VehicleState) -> np.ndarray:
        e_ned = frames.euler_from_quat(np.array(s.q_ned_frd))
        rates_ned = frames.euler_rates_from_body_rates(e_ned, np.array(s.omega_frd_rad_s))
        parts = (
            frames.nwu_from_ned(s.pos_ned_m),
            frames.nwu_from_ned(s.vel_ned_m_s),
            frames.euler_nwu_from_ned(e_ned),
            frames.euler_nwu_from_ned(rates_ned),
        )
        return np.array([float(v) for part in parts for v in part])

    def state(self, x: np.ndarray) -> VehicleState:
        pos, vel, q, omega = kernels.thesis_state_s(x)
        return VehicleState(pos, vel, q, omega)

    def set_input(self, torque_frd_nm: Vec3, thrust_n: float) -> None:
        """Hold torques (given in FRD, converted to FLU) and thrust until the next call."""
        c = self.com_frd
        self.u[:] = kernels.thesis_input_s(*torque_frd_nm, thrust_n, c[0], c[1])

    def step(self, t: float, x: np.ndarray, h: float) -> np.ndarray:
        return kernels.thesis_rk4(x, self.u, self.params, h)


class IdealInnerLoop:
    """Point mass whose acceleration is the position law's command, evaluated at every stage."""

    def __init__(self, scenario: Scenario, accel_law: Callable[[Vec3, Vec3], Vec3]) -> None:
        self.law = accel_law

    def initial(self, s: VehicleState) -> list[float]:
        return [*s.pos_ned_m, *s.vel_ned_m_s]

    def state(self, x: Sequence[float]) -> VehicleState:
        return VehicleState(
            (x[0], x[1], x[2]), (x[3], x[4], x[5]), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        )

    def _rhs(self, t: float, x: list[float]) -> list[float]:
        a = self.law((x[0], x[1], x[2]), (x[3], x[4], x[5]))
        return [x[3], x[4], x[5], a[0], a[1], a[2]]

    def step(self, t: float, x: list[float], h: float) -> list[float]:
        return rk4_step(self._rhs, t, x, h)
