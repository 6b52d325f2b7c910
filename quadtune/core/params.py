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


# Physical ranges of positions, heights and speeds (every value reaches a ULog as float32, and
# several a PX4 parameter): far beyond any flight, well inside float32's exact integers.
_PLANE = {"ge": -1e6, "le": 1e6}  # m, a position in the local frame (1000 km)
_HEIGHT = {"ge": -1e4, "le": 1e4}  # m, above the local origin
_SPEED = {"ge": 0.0, "le": 100.0}  # m/s, along the path
_LENGTH = {"gt": 0.0, "le": 1e5}  # m, a radius or semi-axis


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
    center_m: Vec2 = field(default=(-0.65, 0.6), metadata=_PLANE)
    radius_m: float = field(default=0.4, metadata=_LENGTH)
    form: Literal["distance", "squared"] = "distance"  # circle: r - R, or r^2 - R^2
    semi_axes_m: Vec2 = field(default=(0.5, 0.3), metadata=_LENGTH)
    rotation_deg: float = 0.0  # ellipse/superellipse major axis from north, towards east
    exponent: float = field(default=4.0, metadata={"ge": 2.0})  # superellipse |u|^n + |v|^n
    point_m: Vec2 = field(default=(0.0, 0.0), metadata=_PLANE)  # line: a point on it
    heading_deg: float = 0.0  # line: direction from north, towards east
    expression: str | None = None  # shape "expression": f in x, y, e.g. "(x+0.65)**2 + ..."
    bounds_m: tuple[float, float, float, float] = field(
        default=(-10.0, 10.0, -10.0, 10.0), metadata=_PLANE
    )  # x0, x1, y0, y1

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
    offset_m: float = field(default=0.0, metadata=_PLANE)
    box_m: tuple[float, float, float, float] = field(
        default=(0.0, 1.0, 0.0, 1.0), metadata=_PLANE
    )  # x0, x1, y0, y1
    vertices_m: tuple[Vec2, ...] = ()  # polygon, any orientation
    z_ref_m: float | None = field(default=None, metadata=_HEIGHT)
    v_ref_m_s: float | None = field(default=None, metadata=_SPEED)

    def check(self) -> None:
        if self.kind == "polygon" and len(self.vertices_m) < 3:
            raise ConfigError("vertices_m: expected at least 3 vertices for a polygon")
        if self.kind == "halfplane" and math.hypot(*self.normal) == 0.0:
            raise ConfigError("normal: expected a non-zero vector")


@dataclass(frozen=True)
class Movement:
    """Piecewise-constant references and the direction of travel."""

    z_ref_m: float = field(default=0.85, metadata=_HEIGHT)  # above the local origin, up
    v_ref_m_s: float = field(default=0.3, metadata=_SPEED)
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
    ref_derivatives: Literal["zero", "filtered", "analytic"] = "filtered"
    ref_filter_tau_s: float = _pos(0.05)
    # age of the position/velocity measurements the law gets (s); the law first predicts the
    # state forward by it with the acceleration the attitude and thrust give (0: no prediction)
    position_delay_s: float = field(default=0.0, metadata={"ge": 0.0, "le": 0.5})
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

    def check(self) -> None:
        """Wind acts on the vehicle only through the drag: wind without drag is refused."""
        windy = any(v != 0.0 for v in self.mean_ned_m_s) or self.gust_std_m_s > 0.0
        if windy and self.drag_coeff_n_s_m == 0.0:
            raise ConfigError(
                "drag_coeff_n_s_m: expected > 0 when the wind is set (wind pushes the vehicle"
                " only through the drag; about 0.1-1 N s/m for a small quad, PX4 SIH uses 1.0),"
                " got 0"
            )


@dataclass(frozen=True)
class Disturbances:
    """Centre-of-mass offset (a constant torque under thrust) and wind."""

    com_offset_frd_m: Vec3 = (0.0, 0.0, 0.0)
    # the plant's true mass is (1 + mass_error_frac) * vehicle.mass_kg; the controller keeps
    # vehicle.mass_kg (a payload or a wrong mass estimate)
    mass_error_frac: float = field(default=0.0, metadata={"gt": -0.9, "lt": 10.0})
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


def _ge0(default: float) -> float:
    return field(default=default, metadata={"ge": 0.0})


@dataclass(frozen=True)
class Px4:
    """The PX4 parameters the sitl models, named and scaled as PX4 names them: the values PX4
    SITL with SIH reports (PX4 defaults, airframe 10040's MC_ROLL_P/MC_PITCH_P 4.0, SYS_HITL 0).

    Angles and rates in degrees (``*_MAX`` deg/s, ``MPC_TILTMAX_AIR`` deg), as PX4 stores them;
    thrusts normalised 0..1; times in s; gains in PX4's units (``MC_*RATE_*`` per rad/s of error
    in normalised torque, ``MPC_*_ACC`` in m/s^2 per m/s).
    """

    MC_ROLL_P: float = _pos(4.0)  # SIH airframe 10040 (PX4's generic default is 6.5)
    MC_PITCH_P: float = _pos(4.0)
    MC_YAW_P: float = _pos(2.8)
    MC_YAW_WEIGHT: float = field(default=0.4, metadata={"ge": 0.0, "le": 1.0})
    MC_ROLLRATE_P: float = _ge0(0.15)
    MC_ROLLRATE_I: float = _ge0(0.2)
    MC_ROLLRATE_D: float = _ge0(0.003)
    MC_RR_INT_LIM: float = _ge0(0.3)
    MC_PITCHRATE_P: float = _ge0(0.15)
    MC_PITCHRATE_I: float = _ge0(0.2)
    MC_PITCHRATE_D: float = _ge0(0.003)
    MC_PR_INT_LIM: float = _ge0(0.3)
    MC_YAWRATE_P: float = _ge0(0.2)
    MC_YAWRATE_I: float = _ge0(0.1)
    MC_YAWRATE_D: float = _ge0(0.0)
    MC_YR_INT_LIM: float = _ge0(0.3)
    MC_ROLLRATE_MAX: float = _pos(220.0)
    MC_PITCHRATE_MAX: float = _pos(220.0)
    MC_YAWRATE_MAX: float = _pos(200.0)
    MPC_XY_P: float = _pos(0.95)
    MPC_XY_VEL_P_ACC: float = _pos(1.8)
    MPC_XY_VEL_I_ACC: float = _ge0(0.4)
    MPC_XY_VEL_D_ACC: float = _ge0(0.2)
    MPC_Z_P: float = _pos(1.0)
    MPC_Z_VEL_P_ACC: float = _pos(4.0)
    MPC_Z_VEL_I_ACC: float = _ge0(2.0)
    MPC_Z_VEL_D_ACC: float = _ge0(0.0)
    MPC_THR_HOVER: float = field(default=0.5, metadata={"ge": 0.1, "le": 0.8})
    MPC_THR_MIN: float = field(default=0.12, metadata={"ge": 0.05, "le": 1.0})
    MPC_THR_MAX: float = field(default=1.0, metadata={"gt": 0.0, "le": 1.0})
    MPC_THR_XY_MARG: float = field(default=0.3, metadata={"ge": 0.0, "le": 0.5})
    MPC_TILTMAX_AIR: float = field(default=45.0, metadata={"gt": 0.0, "le": 89.0})
    MPC_XY_VEL_MAX: float = _pos(12.0)
    MPC_Z_VEL_MAX_UP: float = _pos(3.0)
    MPC_Z_VEL_MAX_DN: float = _pos(1.5)
    MPC_TKO_SPEED: float = _pos(1.5)
    MPC_LAND_SPEED: float = _pos(0.7)
    MIS_TAKEOFF_ALT: float = _pos(2.5)
    COM_OF_LOSS_T: float = _pos(1.0)
    COM_DISARM_LAND: float = _ge0(2.0)
    COM_DISARM_PRFLT: float = _ge0(10.0)
    LNDMC_TRIG_TIME: float = _pos(1.0)
    LNDMC_Z_VEL_MAX: float = _pos(0.25)
    MAV_SYS_ID: int = field(default=1, metadata={"ge": 1, "le": 250})
    COM_OBL_RC_ACT: int = field(default=0, metadata={"ge": 0, "le": 7})  # 0: fail over to POSCTL
    COM_RC_IN_MODE: int = field(default=1, metadata={"ge": 0, "le": 4})  # 1: MAVLink joystick only
    SENS_EN_GPSSIM: int = field(default=1, metadata={"ge": 0, "le": 1})
    SYS_HITL: int = field(default=0, metadata={"ge": -1, "le": 2})  # PX4 SITL with SIH reports 0

    def check(self) -> None:
        if not self.MPC_THR_MIN < self.MPC_THR_HOVER < self.MPC_THR_MAX:
            raise ConfigError(
                "MPC_THR_HOVER: expected MPC_THR_MIN < MPC_THR_HOVER < MPC_THR_MAX, got "
                f"{self.MPC_THR_MIN:g} / {self.MPC_THR_HOVER:g} / {self.MPC_THR_MAX:g}"
            )


@dataclass(frozen=True)
class Sitl:
    """``quadtune sitl``: the PX4 stand-in's parameters and loop rates (Hz)."""

    px4: Px4 = Px4()
    rate_loop_hz: float = _pos(250.0)  # attitude and rate controllers, as PX4's gyro loop
    position_loop_hz: float = _pos(50.0)  # position/velocity controller, as the estimate rate
    offboard_warmup_s: float = _ge0(1.0)  # setpoints must stream this long before OFFBOARD
    # an off-board attitude setpoint reaches the attitude loop this much later (s): PX4's dead
    # time beyond what the modelled loops have (identify --write fits it to the vehicle's)
    attitude_delay_s: float = field(default=0.0, metadata={"ge": 0.0, "le": 0.5})


@dataclass(frozen=True)
class Offboard:
    """How ``quadtune fly`` runs the position law on PX4 off-board (SET_ATTITUDE_TARGET).

    PX4's attitude and rate loops are the inner loop. ``lag_s`` is the inner-loop lag the state
    is predicted ahead by (0 turns prediction off; None: 1 / MC_ROLL_P read from the vehicle);
    ``drag_coeff_n_s_m`` a linear-drag feed-forward; ``ki_f``, ``ki_z`` (1/s^3) and ``ki_v``
    (1/s^2) integral action on F, Z and V, each bounded by ``integral_limit_m_s2``. The rest
    are the stop rules and stream rates.
    """

    position_source: Literal["local_position_ned", "odometry"] = "local_position_ned"
    lag_s: float | None = field(default=None, metadata={"ge": 0.0, "le": 1.0})
    drag_coeff_n_s_m: float = field(default=0.0, metadata={"ge": 0.0})
    ki_f: float = field(default=2.0, metadata={"ge": 0.0})
    ki_z: float = field(default=1.0, metadata={"ge": 0.0})
    ki_v: float = field(default=2.0, metadata={"ge": 0.0})
    # lead on the tilt sent (s; 0 off) against PX4's first-order attitude response, and the
    # low-pass time constant of its derivative (s)
    lead_s: float = field(default=0.0, metadata={"ge": 0.0, "le": 1.0})
    lead_filter_s: float = field(default=0.05, metadata={"ge": 0.005, "le": 1.0})
    # the law's velocity: the slope of the position estimate below 1 / (2 pi velocity_blend_s)
    # Hz, the estimator's velocity above (s; 0: the estimator's velocity as it is)
    velocity_blend_s: float = field(default=0.0, metadata={"ge": 0.0, "le": 10.0})
    # PX4's attitude response to the tilt fly sends, as a first-order lag plus dead time (s;
    # `quadtune identify` measures both): design's model of the inner loop (null: 1 / MC_ROLL_P
    # of sitl.px4, no dead time); design for fly when set
    attitude_time_constant_s: float | None = field(default=None, metadata={"gt": 0.0, "le": 2.0})
    attitude_dead_time_s: float = field(default=0.0, metadata={"ge": 0.0, "le": 1.0})
    integral_limit_m_s2: float = _pos(2.0)
    position_rate_hz: float = field(default=100.0, metadata={"ge": 50.0, "le": 1000.0})
    attitude_rate_hz: float = field(default=100.0, metadata={"gt": 0.0, "le": 1000.0})
    heartbeat_rate_hz: float = field(default=10.0, metadata={"ge": 1.0, "le": 100.0})
    pre_stream_s: float = field(default=1.2, metadata={"ge": 1.0})
    # a requested mode must show within this (s); a refused OFFBOARD is asked again meanwhile
    mode_confirm_s: float = field(default=3.0, metadata={"ge": 0.5, "le": 120.0})
    stream_timeout_s: float = _pos(0.3)
    fence_margin_m: float = field(default=1.0, metadata={"ge": 0.0})
    fence_height_m: Vec2 = (0.2, 3.0)  # height band above the local origin, positive up
    limit_stop_s: float = _pos(1.0)  # tilt or thrust limit active continuously this long
    # fly's "steady" tracking numbers start this long after engagement (at most half of it)
    steady_after_s: float = field(default=10.0, metadata={"ge": 0.0, "le": 3600.0})

    def check(self) -> None:
        lo, hi = self.fence_height_m
        if not lo < hi:
            raise ConfigError(
                f"fence_height_m: expected [low, high] with low < high, got {lo}, {hi}"
            )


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
    offboard: Offboard = Offboard()
    sitl: Sitl = Sitl()
