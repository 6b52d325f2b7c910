"""PX4 (v1.14 and later, names as in v1.16) uORB field lists for the topics quadtune writes.

Fields are ``(ULog type, name)`` in the order of PX4's ``msg/*.msg`` definitions (the PX4 logger
itself reorders them by size and adds padding; readers go by name, so either order reads the
same). :func:`topic` builds a :class:`~quadtune.ulog.writer.TopicData` from only the columns a
caller has and fills the rest: zeros, or NaN for the float fields PX4 leaves NaN when unset
(all of ``trajectory_setpoint``).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from quadtune.core.errors import LogError
from quadtune.px4.nav_state import ARMING_STATE_ARMED, NAV_STATE_NAMES
from quadtune.ulog.writer import ULOG_TYPES, TopicData, flat_names

__all__ = ["PX4_TOPICS", "NAV_STATE_NAMES", "ARMING_STATE_ARMED", "topic", "local_position"]

F = tuple[tuple[str, str], ...]

_TS: F = (("uint64_t", "timestamp"), ("uint64_t", "timestamp_sample"))

PX4_TOPICS: dict[str, F] = {
    "vehicle_local_position": _TS
    + (
        ("bool", "xy_valid"),
        ("bool", "z_valid"),
        ("bool", "v_xy_valid"),
        ("bool", "v_z_valid"),
        ("float", "x"),
        ("float", "y"),
        ("float", "z"),
        ("float[2]", "delta_xy"),
        ("uint8_t", "xy_reset_counter"),
        ("float", "delta_z"),
        ("uint8_t", "z_reset_counter"),
        ("float", "vx"),
        ("float", "vy"),
        ("float", "vz"),
        ("float", "z_deriv"),
        ("float[2]", "delta_vxy"),
        ("uint8_t", "vxy_reset_counter"),
        ("float", "delta_vz"),
        ("uint8_t", "vz_reset_counter"),
        ("float", "ax"),
        ("float", "ay"),
        ("float", "az"),
        ("float", "heading"),
        ("float", "heading_var"),
        ("float", "unaided_heading"),
        ("float", "delta_heading"),
        ("uint8_t", "heading_reset_counter"),
        ("bool", "heading_good_for_control"),
        ("float", "tilt_var"),
        ("bool", "xy_global"),
        ("bool", "z_global"),
        ("uint64_t", "ref_timestamp"),
        ("double", "ref_lat"),
        ("double", "ref_lon"),
        ("float", "ref_alt"),
        ("float", "dist_bottom"),
        ("float", "dist_bottom_var"),
        ("float", "delta_dist_bottom"),
        ("uint8_t", "dist_bottom_reset_counter"),
        ("bool", "dist_bottom_valid"),
        ("uint8_t", "dist_bottom_sensor_bitfield"),
        ("float", "eph"),
        ("float", "epv"),
        ("float", "evh"),
        ("float", "evv"),
        ("bool", "dead_reckoning"),
        ("float", "vxy_max"),
        ("float", "vz_max"),
        ("float", "hagl_min"),
        ("float", "hagl_max_z"),
        ("float", "hagl_max_xy"),
    ),
    "vehicle_attitude": _TS
    + (("float[4]", "q"), ("float[4]", "delta_q_reset"), ("uint8_t", "quat_reset_counter")),
    "vehicle_attitude_setpoint": (
        ("uint64_t", "timestamp"),
        ("float", "yaw_sp_move_rate"),
        ("float[4]", "q_d"),
        ("float[3]", "thrust_body"),
        ("bool", "reset_integral"),
        ("bool", "fw_control_yaw_wheel"),
    ),
    "vehicle_rates_setpoint": (
        ("uint64_t", "timestamp"),
        ("float", "roll"),
        ("float", "pitch"),
        ("float", "yaw"),
        ("float[3]", "thrust_body"),
        ("bool", "reset_integral"),
    ),
    "vehicle_angular_velocity": _TS + (("float[3]", "xyz"), ("float[3]", "xyz_derivative")),
    "vehicle_torque_setpoint": _TS + (("float[3]", "xyz"),),
    "vehicle_thrust_setpoint": _TS + (("float[3]", "xyz"),),
    "actuator_motors": _TS + (("uint16_t", "reversible_flags"), ("float[12]", "control")),
    "vehicle_status": (
        ("uint64_t", "timestamp"),
        ("uint64_t", "armed_time"),
        ("uint64_t", "takeoff_time"),
        ("uint8_t", "arming_state"),
        ("uint8_t", "latest_arming_reason"),
        ("uint8_t", "latest_disarming_reason"),
        ("uint64_t", "nav_state_timestamp"),
        ("uint8_t", "nav_state_user_intention"),
        ("uint8_t", "nav_state"),
        ("uint8_t", "executor_in_charge"),
        ("uint32_t", "valid_nav_states_mask"),
        ("uint32_t", "can_set_nav_states_mask"),
        ("uint16_t", "failure_detector_status"),
        ("uint8_t", "hil_state"),
        ("uint8_t", "vehicle_type"),
        ("bool", "failsafe"),
        ("bool", "failsafe_and_user_took_over"),
        ("uint8_t", "failsafe_defer_state"),
        ("bool", "gcs_connection_lost"),
        ("uint8_t", "gcs_connection_lost_counter"),
        ("bool", "high_latency_data_link_lost"),
        ("bool", "is_vtol"),
        ("bool", "is_vtol_tailsitter"),
        ("bool", "in_transition_mode"),
        ("bool", "in_transition_to_fw"),
        ("uint8_t", "system_type"),
        ("uint8_t", "system_id"),
        ("uint8_t", "component_id"),
        ("bool", "safety_button_available"),
        ("bool", "safety_off"),
        ("bool", "power_input_valid"),
        ("bool", "usb_connected"),
        ("bool", "open_drone_id_system_present"),
        ("bool", "open_drone_id_system_healthy"),
        ("bool", "parachute_system_present"),
        ("bool", "parachute_system_healthy"),
        ("bool", "rc_calibration_in_progress"),
        ("bool", "calibration_enabled"),
        ("bool", "pre_flight_checks_pass"),
    ),
    "vehicle_land_detected": (
        ("uint64_t", "timestamp"),
        ("bool", "freefall"),
        ("bool", "ground_contact"),
        ("bool", "maybe_landed"),
        ("bool", "landed"),
        ("bool", "in_ground_effect"),
        ("bool", "in_descend"),
        ("bool", "has_low_throttle"),
        ("bool", "vertical_movement"),
        ("bool", "horizontal_movement"),
        ("bool", "rotational_movement"),
        ("bool", "close_to_ground_or_skipped_check"),
        ("bool", "at_rest"),
    ),
    "trajectory_setpoint": (
        ("uint64_t", "timestamp"),
        ("float[3]", "position"),
        ("float[3]", "velocity"),
        ("float[3]", "acceleration"),
        ("float[3]", "jerk"),
        ("float", "yaw"),
        ("float", "yawspeed"),
    ),
}
#: SIH's ground truth: the same message as vehicle_local_position (PX4 logs it under this name).
PX4_TOPICS["vehicle_local_position_groundtruth"] = PX4_TOPICS["vehicle_local_position"]

_NAN_TOPICS = frozenset({"trajectory_setpoint"})


def _expand(name: str, columns: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Split (N, k) arrays given under an array field's base name into flattened columns."""
    out: dict[str, np.ndarray] = {}
    for key, value in columns.items():
        arr = np.asarray(value)
        if arr.ndim == 2:
            out.update({f"{key}[{i}]": arr[:, i] for i in range(arr.shape[1])})
        elif arr.ndim == 1:
            out[key] = arr
        else:
            raise LogError(
                f"topic {name!r}, column {key!r}: expected 1-D or (N, k), got {arr.shape}"
            )
    return out


def topic(name: str, columns: Mapping[str, np.ndarray], multi_id: int = 0) -> TopicData:
    """A PX4 topic from the columns given; the others are zeros (NaN where PX4 means unset).

    ``columns`` use pyulog's flattened names (``"q[0]"``) or an (N, k) array under the base
    name (``"q"``). ``timestamp`` is required; ``timestamp_sample`` defaults to it.
    """
    if name not in PX4_TOPICS:
        raise LogError(f"unknown PX4 topic {name!r}; expected one of {sorted(PX4_TOPICS)}")
    fields = PX4_TOPICS[name]
    cols = _expand(name, columns)
    if "timestamp" not in cols:
        raise LogError(f"topic {name!r}: the 'timestamp' column is required")
    flat = flat_names(fields)
    known = {c for c, _ in flat}
    unknown = sorted(set(cols) - known)
    if unknown:
        raise LogError(f"topic {name!r}: unknown column(s) {unknown}")
    n = len(cols["timestamp"])
    fill_nan = name in _NAN_TOPICS
    full: dict[str, np.ndarray] = {}
    for col, base in flat:
        if col in cols:
            full[col] = cols[col]
        elif col == "timestamp_sample":
            full[col] = cols["timestamp"]
        else:
            kind = np.dtype(ULOG_TYPES[base]).kind
            full[col] = np.full(n, np.nan if (fill_nan and kind == "f") else 0, ULOG_TYPES[base])
    return TopicData(name=name, fields=fields, columns=full, multi_id=multi_id)


def local_position(
    ts: np.ndarray,
    pos_ned_m: np.ndarray,
    vel_ned_m_s: np.ndarray,
    acc_ned_m_s2: np.ndarray,
    heading_rad: np.ndarray,
    accuracy_m: tuple[float, float, float] | None = None,
    name: str = "vehicle_local_position",
) -> TopicData:
    """``vehicle_local_position`` with every validity flag set: NED position (m), velocity
    (m/s), acceleration (m/s^2), each (N, 3), and heading (rad, N) at timestamps ``ts`` (us).

    ``accuracy_m``: (eph, epv, evh = evv) as the estimator reports them (zeros if None);
    ``name``: ``vehicle_local_position_groundtruth`` for SIH's truth.
    """
    ones = np.ones(len(ts), dtype=np.uint8)
    eph, epv, ev = accuracy_m or (0.0, 0.0, 0.0)
    return topic(
        name,
        {
            "eph": np.full(len(ts), eph, np.float32),
            "epv": np.full(len(ts), epv, np.float32),
            "evh": np.full(len(ts), ev, np.float32),
            "evv": np.full(len(ts), ev, np.float32),
            "timestamp": ts,
            "xy_valid": ones,
            "z_valid": ones,
            "v_xy_valid": ones,
            "v_z_valid": ones,
            "x": pos_ned_m[:, 0],
            "y": pos_ned_m[:, 1],
            "z": pos_ned_m[:, 2],
            "vx": vel_ned_m_s[:, 0],
            "vy": vel_ned_m_s[:, 1],
            "vz": vel_ned_m_s[:, 2],
            "z_deriv": vel_ned_m_s[:, 2],
            "ax": acc_ned_m_s2[:, 0],
            "ay": acc_ned_m_s2[:, 1],
            "az": acc_ned_m_s2[:, 2],
            "heading": heading_rad,
            "heading_good_for_control": ones,
        },
    )
