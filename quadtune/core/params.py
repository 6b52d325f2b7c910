"""Typed, frozen parameters: one dataclass per config section, field names = YAML keys.

Field metadata carries range checks that :mod:`quadtune.config` enforces at load:
``gt``/``ge``/``le``/``lt`` bound a number (every element of a tuple). ``check()`` methods hold
cross-field rules. Defaults are the thesis's flight (control-law.md section 9). There is no global
mutable state: a scenario is a value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from quadtune.core.errors import ConfigError

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
G_M_S2 = 9.80665  # standard gravity, as PX4's CONSTANTS_ONE_G


def _pos(default: float, **kw: float) -> float:
    return field(default=default, metadata={"gt": 0.0, **kw})


@dataclass(frozen=True)
class Vehicle:
    """Rigid-body and motor parameters (SI)."""

    mass_kg: float = _pos(1.0, ge=1e-3, le=1e4)  # a quadrotor: 1 g to 10 t
    inertia_kg_m2: Vec3 = field(
        default=(0.0110, 0.0110, 0.0210), metadata={"gt": 0.0, "ge": 1e-9, "le": 1e6}
    )
    arm_length_m: float = _pos(0.17)
    moment_coeff_m: float = _pos(0.016)  # lambda: yaw torque per newton of rotor thrust
    motor_max_thrust_n: float = _pos(6.0)
    motor_time_constant_s: float = field(default=0.03, metadata={"ge": 0.0})

    def check(self) -> None:
        if 4 * self.motor_max_thrust_n <= self.mass_kg * G_M_S2:
            raise ConfigError(
                "motor_max_thrust_n: expected 4 x max thrust > weight "
                f"{self.mass_kg * G_M_S2:.2f} N, got 4 x {self.motor_max_thrust_n:g} N"
            )


@dataclass(frozen=True)
class Trajectory:
    """The planar curve f(x, y) = 0, x north and y east in PX4's local frame (m)."""

    shape: Literal["circle", "ellipse", "line", "superellipse", "expression"] = "circle"
    center_m: Vec2 = (-0.65, 0.6)
    radius_m: float = _pos(0.4)
    form: Literal["distance", "squared"] = "distance"  # circle: r - R, or r^2 - R^2
    semi_axes_m: Vec2 = field(default=(0.5, 0.3), metadata={"gt": 0.0})
    rotation_deg: float = 0.0  # ellipse/superellipse major axis from north, towards east
    exponent: float = field(default=4.0, metadata={"ge": 2.0})  # superellipse |u|^n + |v|^n
    point_m: Vec2 = (0.0, 0.0)  # line: a point on it
    heading_deg: float = 0.0  # line: direction from north, towards east
    expression: str | None = None  # shape "expression": f in x, y, e.g. "(x+0.65)**2 + ..."
    bounds_m: tuple[float, float, float, float] = (-10.0, 10.0, -10.0, 10.0)  # x0, x1, y0, y1

    def check(self) -> None:
        if self.shape == "expression" and not self.expression:
            raise ConfigError("expression: expected a formula in x and y, got nothing")
        x0, x1, y0, y1 = self.bounds_m
        if not (x0 < x1 and y0 < y1):
            raise ConfigError(f"bounds_m: expected x0<x1, y0<y1, got {self.bounds_m}")


@dataclass(frozen=True)
class Region:
    """A region of the plane with its own z_ref and/or v_ref; the first match wins."""

    kind: Literal["halfplane", "box", "polygon"] = "box"
    normal: Vec2 = (1.0, 0.0)  # halfplane: points with normal . p >= offset_m
    offset_m: float = 0.0
    box_m: tuple[float, float, float, float] = (0.0, 1.0, 0.0, 1.0)  # x0, x1, y0, y1
    vertices_m: tuple[Vec2, ...] = ()  # polygon, any orientation
    z_ref_m: float | None = None
    v_ref_m_s: float | None = field(default=None, metadata={"ge": 0.0})

    def check(self) -> None:
        if self.kind == "polygon" and len(self.vertices_m) < 3:
            raise ConfigError("vertices_m: expected at least 3 vertices for a polygon")
        if self.kind == "halfplane" and math.hypot(*self.normal) == 0.0:
            raise ConfigError("normal: expected a non-zero vector")


@dataclass(frozen=True)
class Movement:
    """Piecewise-constant references and the direction of travel."""

    z_ref_m: float = 0.85  # height above the local origin, positive up
    v_ref_m_s: float = field(default=0.3, metadata={"ge": 0.0})
    regions: tuple[Region, ...] = ()
    direction: Literal["ccw", "cw"] = "ccw"  # seen from above
    yaw_mode: Literal["fixed", "tangent"] = "fixed"
    yaw_deg: float = 0.0
    adaptive_speed: bool = False  # v_eff = min(v_ref, sqrt(a_lat_max / kappa))
    lateral_accel_fraction: float = field(default=0.5, metadata={"gt": 0.0, "le": 1.0})


@dataclass(frozen=True)
class Gains:
    """Structural-synthesis gains (1/s); all must be positive."""

    k_f: float = _pos(2.06)
    k_z: float = _pos(1.3)
    alpha_f: float = _pos(2.07)
    alpha_z: float = _pos(1.31)
    alpha_v: float = _pos(3.0)
    k_roll: float = _pos(5.0)
    k_pitch: float = _pos(5.0)
    k_yaw: float = _pos(5.0)
    alpha_roll: float = _pos(5.1)
    alpha_pitch: float = _pos(5.1)
    alpha_yaw: float = _pos(5.1)


@dataclass(frozen=True)
class Se3Gains:
    """Gains of the Lee-Leok-McClamroch SE(3) baseline, per axis (SI)."""

    k_x: Vec3 = field(default=(6.0, 6.0, 8.0), metadata={"gt": 0.0})  # N/m per kg
    k_v: Vec3 = field(default=(4.0, 4.0, 5.0), metadata={"gt": 0.0})  # N s/m per kg
    k_r: Vec3 = field(default=(0.6, 0.6, 0.3), metadata={"gt": 0.0})  # N m/rad
    k_omega: Vec3 = field(default=(0.1, 0.1, 0.06), metadata={"gt": 0.0})  # N m s/rad


@dataclass(frozen=True)
class Controller:
    """Which law flies, and the limits and options around it."""

    type: Literal["structural", "se3"] = "structural"
    tilt_max_deg: float = field(default=35.0, metadata={"gt": 0.0, "lt": 90.0})
    min_vertical_thrust_fraction: float = field(default=0.1, metadata={"gt": 0.0, "lt": 1.0})
    ref_derivatives: Literal["zero", "filtered"] = "filtered"
    ref_filter_tau_s: float = _pos(0.05)
    se3: Se3Gains = Se3Gains()


@dataclass(frozen=True)
class Trim:
    """Preflight trim: torque offsets added to the commands, and PX4's MPC_THR_HOVER."""

    # a trim offsets small torques; beyond 100 N m it is not a trim
    torque_frd_nm: Vec3 = field(default=(0.0, 0.0, 0.0), metadata={"ge": -100.0, "le": 100.0})
    hover_thrust: float | None = field(default=None, metadata={"gt": 0.0, "lt": 1.0})


@dataclass(frozen=True)
class Initial:
    """Initial state of the simulated vehicle."""

    pos_ned_m: Vec3 = (-0.65, 0.0, -0.5)
    vel_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    euler_deg: Vec3 = (0.0, 0.0, 0.0)
    omega_frd_rad_s: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Simulation:
    """Plant model and time base."""

    model: Literal["rigid_body", "thesis", "ideal"] = "rigid_body"
    duration_s: float = _pos(30.0)
    control_rate_hz: float = _pos(250.0)
    dt_s: float = _pos(0.001)  # fixed integration step
    log_rate_hz: float = _pos(50.0)
    seed: int = field(default=0, metadata={"ge": 0, "le": 2**64 - 1})  # numpy's seed range
    steady_start_s: float | None = field(default=None, metadata={"ge": 0.0})
    bound_m: float = _pos(50.0)  # leaving |pos| > bound_m in any axis stops the run

    def check(self) -> None:
        for key, rate in (
            ("control_rate_hz", self.control_rate_hz),
            ("log_rate_hz", self.log_rate_hz),
        ):
            ratio = 1.0 / (rate * self.dt_s)
            if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
                raise ConfigError(
                    f"{key}: expected a rate whose period is a whole number of "
                    f"dt_s={self.dt_s:g} s steps, got {rate:g} Hz ({ratio:.4g} steps)"
                )
        if self.steady_start_s is not None and self.steady_start_s >= self.duration_s:
            raise ConfigError(
                f"steady_start_s: expected < duration_s={self.duration_s:g}, "
                f"got {self.steady_start_s:g}"
            )


@dataclass(frozen=True)
class Wind:
    """Wind: a constant part plus first-order (Gauss-Markov) gusts; linear drag."""

    mean_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    gust_std_m_s: float = field(default=0.0, metadata={"ge": 0.0})
    gust_tau_s: float = _pos(2.0)
    drag_coeff_n_s_m: float = field(default=0.0, metadata={"ge": 0.0})


@dataclass(frozen=True)
class Disturbances:
    """Centre-of-mass offset (a constant torque under thrust) and wind."""

    com_offset_frd_m: Vec3 = (0.0, 0.0, 0.0)
    wind: Wind = Wind()


@dataclass(frozen=True)
class PositionSensor:
    """Mocap-like position/velocity: rate, white noise, optional delay."""

    rate_hz: float = _pos(50.0)
    pos_noise_std_m: float = field(default=0.0, metadata={"ge": 0.0})
    vel_noise_std_m_s: float = field(default=0.0, metadata={"ge": 0.0})
    delay_s: float = field(default=0.0, metadata={"ge": 0.0})


@dataclass(frozen=True)
class AttitudeSensor:
    """Attitude and body-rate estimates: rate, white noise, optional delay."""

    rate_hz: float = _pos(250.0)
    angle_noise_std_deg: float = field(default=0.0, metadata={"ge": 0.0})
    rate_noise_std_deg_s: float = field(default=0.0, metadata={"ge": 0.0})
    delay_s: float = field(default=0.0, metadata={"ge": 0.0})


@dataclass(frozen=True)
class Sensors:
    position: PositionSensor = PositionSensor()
    attitude: AttitudeSensor = AttitudeSensor()


@dataclass(frozen=True)
class Scenario:
    """A whole scenario: what `simulate` flies and what `upload` pushes."""

    vehicle: Vehicle = Vehicle()
    trajectory: Trajectory = Trajectory()
    movement: Movement = Movement()
    gains: Gains = Gains()
    controller: Controller = Controller()
    trim: Trim = Trim()
    initial: Initial = Initial()
    simulation: Simulation = Simulation()
    disturbances: Disturbances = Disturbances()
    sensors: Sensors = Sensors()
