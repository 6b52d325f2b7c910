"""The named parameter sets of the control laws: gains, references, limits, yaw mode.

Each is a NamedTuple, read by field name everywhere (never unpacked by position), so two
gains cannot trade places unnoticed. The per-step functions of :mod:`quadtune.core.position`,
:mod:`quadtune.core.refderiv`, :mod:`quadtune.core.attitude` and :mod:`quadtune.core.se3`
read only the fields; the compiled loop hands them numpy records with the same field names
(:mod:`quadtune.sim.compiled_records`), the Python side these tuples. Units: SI (m, s, rad,
N, kg).
"""

from __future__ import annotations

from typing import NamedTuple


class LawGains(NamedTuple):
    """The structural position law's gains (docs/control-law.md section 3), 1/s."""

    k_f: float  # S_f = F' + k_f F
    alpha_f: float  # S_f' = -alpha_f S_f
    alpha_v: float  # S_v' = -alpha_v S_v
    k_z: float  # S_z = Z' + k_z Z
    alpha_z: float  # S_z' = -alpha_z S_z


class PositionLaw(NamedTuple):
    """The gains and options of :func:`quadtune.core.position.structural_accel`."""

    gains: LawGains
    sigma: float  # direction along the level curve, +1 or -1
    adaptive_speed: bool  # v_ref lowered to sqrt(a_lat_max / kappa) in bends
    a_lat_max_m_s2: float


class LawRefs(NamedTuple):
    """The references of the law at a point: height, speed, direction, lateral acceleration
    cap of the speed adaptation (0: off)."""

    z_ref_m: float
    v_ref_m_s: float
    sigma: float
    a_lat_max_m_s2: float


class VehicleLimits(NamedTuple):
    """The mass and the limits applied to a commanded force: vertical floor, tilt cap,
    thrust cap."""

    mass_kg: float
    min_vertical_n: float
    tan_tilt_max: float
    max_thrust_n: float


class YawMode(NamedTuple):
    """How the yaw reference is chosen: along the path's tangent, or fixed."""

    tangent: bool
    fixed_rad: float


class AttitudeGains(NamedTuple):
    """The attitude law's gains per axis (E' + k E, driven by -alpha), 1/s."""

    k_roll: float
    k_pitch: float
    k_yaw: float
    alpha_roll: float
    alpha_pitch: float
    alpha_yaw: float
