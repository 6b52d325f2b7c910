"""The records the compiled loop (:mod:`quadtune.sim.compiled_loop`) reads and writes, as numpy
structured dtypes: declared here once, read by field name both in the compiled code and in
Python (:mod:`quadtune.sim.compiled_run` fills and reads them).

- :data:`PARAMS`: one flight's scalars. Its ``law``, ``limits``, ``yaw``, ``att_gains`` and
  ``se3_limits`` fields have the fields of the named parameter sets of
  :mod:`quadtune.core.lawparams`, so core's per-step functions read them by the same names.
- :data:`STATE`: the loop's state between steps (the sensors' sample clocks and held samples,
  the reference filter, the latest controls, the status).
- :data:`LIMITS`: the limit counters (vertical floor, tilt cap, thrust cap), as
  :func:`quadtune.core.limits.limit_step` steps them.
- :data:`LOG`: one logged row; its fields are the keys of a flight's log.
"""

from __future__ import annotations

import numpy as np

from quadtune.core.lawparams import (
    AttitudeGains,
    LawGains,
    PositionLaw,
    VehicleLimits,
    YawMode,
)

F8, I8, B1 = np.float64, np.int64, np.bool_


def _record(fields: tuple[str, ...], **types: np.dtype | type) -> np.dtype:
    """A record with these fields, float64 unless ``types`` names another type."""
    return np.dtype([(name, types.get(name, F8)) for name in fields])


LAW_GAINS = _record(LawGains._fields)
VEHICLE_LIMITS = _record(VehicleLimits._fields)
ATTITUDE_GAINS = _record(AttitudeGains._fields)
POSITION_LAW = _record(PositionLaw._fields, gains=LAW_GAINS, adaptive_speed=B1)
YAW_MODE = _record(YawMode._fields, tangent=B1)

PARAMS = np.dtype(
    [
        ("dt_s", F8),
        ("n_steps", I8),
        ("ctrl_every", I8),
        ("log_every", I8),
        ("bound_m", F8),
        ("ctrl_dt_s", F8),
        ("thesis", B1),  # the thesis model (else the rigid body)
        ("law", POSITION_LAW),
        ("limits", VEHICLE_LIMITS),
        ("yaw", YAW_MODE),
        ("z_ref_m", F8),
        ("v_ref_m_s", F8),
        ("att_gains", ATTITUDE_GAINS),
        ("inertia_kg_m2", F8, (3,)),
        ("trim_frd_nm", F8, (3,)),
        ("filtered", B1),  # filtered reference derivatives
        ("tau_s", F8),  # their filter's time constant
        ("mixer_cols", F8, (4, 4)),  # the mixer's rows of B^-1
        ("f_max_n", F8),
        ("pv_period_s", F8),
        ("pv_delay_s", F8),
        ("att_period_s", F8),
        ("att_delay_s", F8),
        ("gust_decay", F8),
        ("wind_mean_ned_m_s", F8, (3,)),
        ("com_xy_frd_m", F8, (2,)),  # CoM offset x, y (thesis model)
        ("hover_n", F8),
        ("analytic", B1),  # reference derivatives from core.refderiv
        ("position_delay_s", F8),  # controller.position_delay_s
        ("se3", B1),  # the SE(3) baseline flies
        ("se3_kx", F8, (3,)),  # its gains, k_x and k_v times the mass
        ("se3_kv", F8, (3,)),
        ("se3_kr", F8, (3,)),
        ("se3_kw", F8, (3,)),
        ("se3_limits", VEHICLE_LIMITS),
    ]
)

#: A sensor's sampling state: samples taken, the oldest kept sample of its delay history and
#: the history's length, the time of the next sample.
SENSOR = np.dtype([("k", I8), ("head", I8), ("count", I8), ("next_t_s", F8)])

STATE = np.dtype(
    [
        ("pv_sensor", SENSOR),
        ("att_sensor", SENSOR),
        ("gust_k", I8),
        ("has_prev", B1),  # the reference filter has a previous reference
        ("rows", I8),  # log rows written
        ("sat_steps", I8),
        ("status", I8),  # 0, a divergence code, or STATUS_GRAD
        ("pv", F8, (6,)),  # held position/velocity measurement
        ("att", F8, (7,)),  # held attitude measurement (q, omega)
        ("gust_ned_m_s", F8, (3,)),
        ("ref_prev", F8, (3,)),  # the reference filter: previous reference, its rates
        ("ref_d", F8, (3,)),
        ("ref_dd", F8, (3,)),
        ("ctrl", F8, (4,)),  # (u_x, u_y, u_z, thrust)
        ("ref", F8, (3,)),
        ("cmd", F8, (4,)),
        ("att_err", F8, (3,)),
        ("stop_t_s", F8),
        ("stop_xy_m", F8, (2,)),
        ("q_last", F8, (4,)),  # the attitude, rates, thrust the law last saw
        ("omega_last", F8, (3,)),
        ("thrust_last", F8),
        ("posc", F8, (6,)),  # the position and velocity the law flew on (delay predicted)
        ("foot", F8, (2,)),  # the SE(3) baseline's reference point on the curve
    ]
)
STATUS_GRAD = 10  # the vehicle reached grad f = 0 (else a divergence code, or 0)

#: One limit counter, the arguments of :func:`quadtune.core.limits.limit_step` and whether it
#: was active at the last step.
COUNTER = np.dtype(
    [
        ("steps", F8),
        ("time_s", F8),
        ("episodes", F8),
        ("first_t_s", F8),
        ("last_t_s", F8),
        ("active", B1),
    ]
)
LIMITS = np.dtype([("vertical", COUNTER), ("tilt", COUNTER), ("thrust", COUNTER)])

#: One log row: time; true position, velocity (NED), attitude (FRD in NED, scalar first) and
#: body rates (FRD); the reference (roll, pitch, yaw); the commanded total thrust and torque
#: (FRD); the motor thrust commands (PX4 order); the attitude error E of the structural law
#: (zeros for other controllers).
LOG = np.dtype(
    [
        ("t_s", F8),
        ("pos_ned_m", F8, (3,)),
        ("vel_ned_m_s", F8, (3,)),
        ("q_ned_frd", F8, (4,)),
        ("omega_frd_rad_s", F8, (3,)),
        ("euler_ref_rad", F8, (3,)),
        ("thrust_n", F8),
        ("torque_frd_nm", F8, (3,)),
        ("motor_thrust_n", F8, (4,)),
        ("att_err_rad", F8, (3,)),
    ]
)


def field_names(dtype: np.dtype) -> tuple[str, ...]:
    """A record dtype's field names, in order."""
    names = dtype.names
    if names is None:
        raise TypeError(f"{dtype} is not a record")
    return names


#: The keys of a flight's log, in the order of a loop's log rows.
LOG_FIELDS = field_names(LOG)
#: The limit counters, in the order of the LIMITS record.
LIMIT_NAMES = field_names(LIMITS)
