"""The sitl's flight as a PX4-style ULog: the topics ``analyze`` and ``trim`` read.

Timestamps are ``START_US + round(t_s * 1e6)`` with ``t_s`` the simulated time. High-rate
topics come at the record rate; ``vehicle_status`` and ``vehicle_land_detected`` at every
change and every 10th record in between (PX4 also publishes those on change). The PX4
parameters at the start are in the header; every accepted PARAM_SET and every commander event
(mode changes, refusals, landing, disarming) is a logged message at its time.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from quadtune import __version__
from quadtune.config import scenario_to_yaml
from quadtune.core import frames
from quadtune.core.params import Scenario
from quadtune.px4.nav_state import ARMING_STATE_ARMED, ARMING_STATE_DISARMED
from quadtune.ulog.px4_msgs import local_position, topic
from quadtune.ulog.sim_log import timestamps_us
from quadtune.ulog.writer import START_US, TopicData, write_ulog

ARMING_STANDBY, ARMING_ARMED = ARMING_STATE_DISARMED, ARMING_STATE_ARMED
STATUS_EVERY = 10


def _state_rows(cols: Mapping[str, np.ndarray]) -> np.ndarray:
    """Indices of records where a state changed, plus every STATUS_EVERY-th one."""
    n = len(cols["t_s"])
    if n == 0:
        return np.zeros(0, dtype=int)
    state = np.column_stack([cols["nav_state"], cols["armed"], cols["landed"]])
    changed = np.flatnonzero(np.any(np.diff(state, axis=0) != 0, axis=1)) + 1
    return np.unique(np.concatenate([[0], changed, np.arange(0, n, STATUS_EVERY)]))


def _first_time_us(ts: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """For each row, the timestamp where the current run of ``mask`` began (0 outside)."""
    out = np.zeros(len(ts), dtype=np.uint64)
    start = 0
    for i, m in enumerate(mask):
        if m and (i == 0 or not mask[i - 1]):
            start = int(ts[i])
        out[i] = start if m else 0
    return out


def _status_topics(cols: Mapping[str, np.ndarray], ts: np.ndarray, sysid: int) -> list[TopicData]:
    rows = _state_rows(cols)
    sts = ts[rows]
    armed = cols["armed"][rows] > 0
    landed = cols["landed"][rows] > 0
    nav = cols["nav_state"][rows].astype(np.uint8)
    m = len(rows)
    status = topic(
        "vehicle_status",
        {
            "timestamp": sts,
            "arming_state": np.where(armed, ARMING_ARMED, ARMING_STANDBY).astype(np.uint8),
            "nav_state": nav,
            "nav_state_user_intention": cols["intended"][rows].astype(np.uint8)
            if "intended" in cols
            else nav,
            "nav_state_timestamp": sts,
            "armed_time": _first_time_us(sts, armed),
            "takeoff_time": _first_time_us(sts, armed & ~landed),
            "vehicle_type": np.ones(m, np.uint8),  # rotary wing
            "system_type": np.full(m, 2, np.uint8),  # MAV_TYPE_QUADROTOR
            "system_id": np.full(m, sysid, np.uint8),
            "component_id": np.ones(m, np.uint8),
            "pre_flight_checks_pass": np.ones(m, np.uint8),
        },
    )
    land = topic(
        "vehicle_land_detected",
        {
            "timestamp": sts,
            "landed": landed.astype(np.uint8),
            "maybe_landed": landed.astype(np.uint8),
            "ground_contact": landed.astype(np.uint8),
            "at_rest": landed.astype(np.uint8),
        },
    )
    return [status, land]


def _state_topics(
    cols: Mapping[str, np.ndarray], ts: np.ndarray, accuracy_m: tuple[float, float, float]
) -> list[TopicData]:
    """What the vehicle did: the estimate (vehicle_local_position) and SIH's truth
    (vehicle_local_position_groundtruth), attitude, body rates, motors."""
    n = len(ts)
    q, pos, vel, acc = cols["q"], cols["pos"], cols["vel"], cols["acc"]
    heading = frames.euler_from_quat(q)[:, 2] if n else np.zeros(0)
    est_pos, est_vel = cols.get("est_pos", pos), cols.get("est_vel", vel)
    return [
        local_position(ts, est_pos, est_vel, acc, heading, accuracy_m),
        local_position(ts, pos, vel, acc, heading, name="vehicle_local_position_groundtruth"),
        topic("vehicle_attitude", {"timestamp": ts, "q": q}),
        topic("vehicle_angular_velocity", {"timestamp": ts, "xyz": cols["omega"]}),
        topic(
            "actuator_motors",
            {"timestamp": ts, "control": np.hstack([cols["motors"], np.full((n, 8), np.nan)])},
        ),
    ]


def _setpoint_topics(cols: Mapping[str, np.ndarray], ts: np.ndarray) -> list[TopicData]:
    """What the controllers asked for, loop by loop."""
    n = len(ts)
    thrust_body = np.column_stack([np.zeros(n), np.zeros(n), -cols["thrust_sp"]])
    rate_sp = cols["rate_sp"]
    return [
        topic(
            "vehicle_attitude_setpoint",
            {"timestamp": ts, "q_d": cols["q_sp"], "thrust_body": thrust_body},
        ),
        topic(
            "vehicle_rates_setpoint",
            {
                "timestamp": ts,
                "roll": rate_sp[:, 0],
                "pitch": rate_sp[:, 1],
                "yaw": rate_sp[:, 2],
                "thrust_body": thrust_body,
            },
        ),  # fmt: skip
        topic("vehicle_torque_setpoint", {"timestamp": ts, "xyz": cols["torque_norm"]}),
        topic("vehicle_thrust_setpoint", {"timestamp": ts, "xyz": thrust_body}),
        topic(
            "trajectory_setpoint",
            {
                "timestamp": ts,
                "position": cols["traj_pos"],
                "velocity": cols["traj_vel"],
                "yaw": cols["traj_yaw"],
            },
        ),  # fmt: skip
    ]


def build_topics(
    cols: Mapping[str, np.ndarray],
    sysid: int = 1,
    accuracy_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> list[TopicData]:
    """The PX4 topics of a sitl flight record (:class:`~quadtune.sim.px4.record.FlightRecord`);
    ``accuracy_m``: the estimator's (eph, epv, evh)."""
    ts = timestamps_us(cols["t_s"])
    return [
        *_state_topics(cols, ts, accuracy_m),
        *_setpoint_topics(cols, ts),
        *_status_topics(cols, ts, sysid),
    ]


def write_sitl_ulog(
    path: Path,
    scenario: Scenario,
    cols: Mapping[str, np.ndarray],
    params: Mapping[str, int | float],
    messages: Sequence[tuple[float, int, str]],
    accuracy_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> None:
    """Write the flight at ``path`` atomically; ``messages`` are (t_s, level, text);
    ``accuracy_m`` the estimator's reported (eph, epv, evh)."""
    info: dict[str, str | int | float] = {
        "sys_name": "quadtune sitl",
        "ver_sw": __version__,
        "sys_mcu": "simulation",
        "sys_toolchain": "quadtune sitl (PX4-like controllers on the rigid body)",
        "ver_hw": "SITL",
        "quadtune_config": scenario_to_yaml(scenario),
    }
    logged = [(START_US, 6, f"quadtune {__version__}: sitl")]
    logged += [(int(timestamps_us(np.array([t]))[0]), lvl, text) for t, lvl, text in messages]
    write_ulog(
        path,
        build_topics(cols, int(params.get("MAV_SYS_ID", 1)), accuracy_m),
        start_timestamp_us=START_US,
        info=info,
        parameters=params,
        logged_messages=logged,
    )
