"""A simulation as a PX4-format ULog (NED/FRD, PX4 field names and units).

Timestamps are ``START_US + round(t_s * 1e6)``, so ``(timestamp - start) / 1e6`` is the
simulation time. The vehicle is armed (``arming_state`` 2), airborne (``landed`` 0) and in
OFFBOARD (``nav_state`` 14) for the whole run. ``trajectory_setpoint`` is the nearest point of
the curve at the reference height, with velocity v_ref along the tangent. Every parameter of
the default map is logged as ``upload`` would set it (:func:`mapped_params`), and the resolved
config as the info string ``quadtune_config``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from quadtune import __version__
from quadtune.config import scenario_to_yaml
from quadtune.core import frames
from quadtune.core.movement import MovementField
from quadtune.core.params import Scenario
from quadtune.px4.nav_state import ARMING_STATE_ARMED, NAV_OFFBOARD
from quadtune.sim.simulate import SimResult
from quadtune.ulog.px4_msgs import local_position, topic
from quadtune.ulog.writer import START_US, TopicData, write_ulog


def mapped_params(scenario: Scenario) -> dict[str, int | float]:
    """Every parameter of the default map that ``upload`` would set for ``scenario``, as stored
    on the vehicle (choices through the map's ``values``; INT32 as int); unset fields left out.

    Limits are not checked here: a simulation may fly gains the vehicle map would refuse.
    """
    from quadtune.mavlink.parammap import load_param_map, resolve_field
    from quadtune.mavlink.params import REAL32

    params: dict[str, int | float] = {}
    for e in load_param_map():
        raw = resolve_field(scenario, e.field)
        if raw is None:
            continue
        if e.values is not None:
            raw = e.values[str(raw)]
        params[e.name] = float(raw) if e.param_type == REAL32 else int(raw)
    return params


def timestamps_us(t_s: np.ndarray) -> np.ndarray:
    """Simulation times (s) to ULog timestamps (uint64 us)."""
    return (START_US + np.round(np.asarray(t_s) * 1e6)).astype(np.uint64)


def _local_position(result: SimResult, ts: np.ndarray) -> TopicData:
    """``vehicle_local_position``: NED position, velocity, acceleration and heading, all valid."""
    log = result.log
    n = len(ts)
    pos, vel = log["pos_ned_m"], log["vel_ned_m_s"]
    acc = np.gradient(vel, log["t_s"], axis=0) if n > 1 else np.zeros_like(vel)
    euler = frames.euler_from_quat(log["q_ned_frd"]) if n else np.zeros((0, 3))
    return local_position(ts, pos, vel, acc, euler[:, 2])


def _status(result: SimResult, ts: np.ndarray) -> list[TopicData]:
    """``vehicle_status`` (armed, OFFBOARD) and ``vehicle_land_detected`` (airborne), slowly."""
    slow = ts[:: max(1, int(round(result.scenario.simulation.log_rate_hz)))]
    m = len(slow)
    status = topic(
        "vehicle_status",
        {
            "timestamp": slow,
            "arming_state": np.full(m, ARMING_STATE_ARMED, np.uint8),
            "nav_state": np.full(m, NAV_OFFBOARD, np.uint8),
            "nav_state_user_intention": np.full(m, NAV_OFFBOARD, np.uint8),
            "armed_time": np.full(m, START_US, np.uint64),
            "takeoff_time": np.full(m, START_US, np.uint64),
            "vehicle_type": np.ones(m, np.uint8),
        },
    )
    return [status, topic("vehicle_land_detected", {"timestamp": slow})]


def build_topics(result: SimResult) -> list[TopicData]:
    """The PX4 topics of a run."""
    log = result.log
    ts = timestamps_us(log["t_s"])
    n = len(ts)
    mixer = result.mixer
    thrust_norm = log["thrust_n"] / mixer.max_thrust_n
    thrust_body = np.stack([np.zeros(n), np.zeros(n), -thrust_norm], axis=1)
    q_d = frames.quat_from_euler(log["euler_ref_rad"]) if n else np.zeros((0, 4))
    motors = np.hstack([log["motor_thrust_n"] / mixer.f_max_n, np.full((n, 8), np.nan)])
    return [
        _local_position(result, ts),
        topic("vehicle_attitude", {"timestamp": ts, "q": log["q_ned_frd"]}),
        topic(
            "vehicle_attitude_setpoint",
            {"timestamp": ts, "q_d": q_d, "thrust_body": thrust_body},
        ),
        topic("vehicle_angular_velocity", {"timestamp": ts, "xyz": log["omega_frd_rad_s"]}),
        topic(
            "vehicle_torque_setpoint",
            {"timestamp": ts, "xyz": mixer.normalise_torque(log["torque_frd_nm"])},
        ),
        topic("vehicle_thrust_setpoint", {"timestamp": ts, "xyz": thrust_body}),
        topic("actuator_motors", {"timestamp": ts, "control": motors}),
        _trajectory_setpoint(result, ts),
        *_status(result, ts),
    ]


def _trajectory_setpoint(result: SimResult, ts: np.ndarray) -> TopicData:
    log = result.log
    s = result.scenario
    n = len(ts)
    if n == 0:
        return topic("trajectory_setpoint", {"timestamp": ts})
    foot = result.curve.project(log["pos_ned_m"][:, :2])
    z_ref, v_ref = MovementField(s.movement).refs(foot[:, 0], foot[:, 1])
    tangent = result.curve.tangent(foot, result.curve.sigma(s.movement.direction))
    yaw = (
        np.arctan2(tangent[:, 1], tangent[:, 0])
        if s.movement.yaw_mode == "tangent"
        else np.full(n, math.radians(s.movement.yaw_deg))
    )
    return topic(
        "trajectory_setpoint",
        {
            "timestamp": ts,
            "position": np.column_stack([foot, frames.down_from_height(z_ref)]),
            "velocity": np.column_stack([tangent * v_ref[:, None], np.zeros(n)]),
            "yaw": yaw,
        },
    )


def write_sim_ulog(result: SimResult, path: Path) -> None:
    """Write the run's ULog at ``path`` (atomically)."""
    s = result.scenario
    info: dict[str, str | int | float] = {
        "sys_name": "quadtune",
        "ver_sw": __version__,
        "sys_mcu": "simulation",
        "sys_toolchain": f"model {s.simulation.model}",
        "ver_hw": "SITL",
        "quadtune_config": scenario_to_yaml(s),
    }
    params = mapped_params(s)
    messages = [(START_US, 6, f"quadtune {__version__}: simulate, model {s.simulation.model}")]
    if result.diverged:
        t_end = (
            int(timestamps_us(result.log["t_s"][-1:])[0]) if len(result.log["t_s"]) else START_US
        )
        messages.append((t_end, 3, f"simulation stopped {result.diverged}"))
    write_ulog(
        path,
        build_topics(result),
        start_timestamp_us=START_US,
        info=info,
        parameters=params,
        logged_messages=messages,
    )
