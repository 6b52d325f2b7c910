"""``fly``'s own ULog: what it received, what the law computed and what it sent.

Timestamps are microseconds of the adapter's monotonic clock since it started
(``START_US + round(t_s * 1e6)``); the info ``fly_start_unix_s`` ties them to wall time. PX4
topics (``vehicle_local_position``, ``vehicle_attitude``, ``vehicle_attitude_setpoint``,
``vehicle_status``, ``vehicle_land_detected``, ``trajectory_setpoint``) are filled from the
MAVLink stream, so ``analyze`` reads the file like a PX4 log. ``trajectory_law`` holds the law:
F, F', Z, V, v_ref, the predicted state, the commanded and integral accelerations, the thrust
in N and as sent, the limit flag and whether the law was engaged. Engagement, stop and every
parameter change are logged messages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quadtune import __version__
from quadtune.core import frames
from quadtune.core.movement import MovementField
from quadtune.core.params import Scenario
from quadtune.core.trajectory import Curve
from quadtune.ulog.px4_msgs import topic
from quadtune.ulog.writer import START_US, TopicData, write_ulog

LAW_FIELDS = (
    "f",
    "f_dot",
    "z_err_m",
    "v_err_m_s",
    "v_ref_m_s",
    "thrust_n",
    "thrust_norm",
    "roll_ref_rad",
    "pitch_ref_rad",
    "yaw_ref_rad",
    "limited",
    "engaged",
)


@dataclass
class FlightRecord:
    """Rows appended during a flight (times in s of the adapter clock)."""

    t0_s: float
    start_unix_s: float
    law: list[tuple[float, ...]] = field(default_factory=list)  # see law_row
    attitude: list[tuple[float, ...]] = field(default_factory=list)  # t, q[4]
    status: list[tuple[float, int, int]] = field(default_factory=list)  # t, nav_state, armed
    landed: list[tuple[float, int]] = field(default_factory=list)  # t, landed 0/1
    messages: list[tuple[float, int, str]] = field(default_factory=list)  # t, level, text
    parameters: dict[str, float] = field(default_factory=dict)

    def log(self, t_s: float, text: str, level: int = 6) -> None:
        self.messages.append((t_s, level, text))


def law_row(t_s: float, pos, vel, cmd, engaged: bool) -> tuple[float, ...]:  # type: ignore[no-untyped-def]
    """One ``law`` row: t, pos[3], vel[3], pos_pred[3], vel_pred[3], q_sp[4], a_cmd[3],
    a_int[3], then LAW_FIELDS."""
    o = cmd.law
    return (
        t_s,
        *pos,
        *vel,
        *cmd.pos_pred_ned_m,
        *cmd.vel_pred_ned_m_s,
        *cmd.q_ned_frd,
        *o.accel_cmd_ned_m_s2,
        *cmd.accel_int_ned_m_s2,
        o.f,
        o.f_dot,
        o.z_err_m,
        o.v_err_m_s,
        o.v_ref_m_s,
        o.thrust_n,
        cmd.thrust_norm,
        o.roll_ref_rad,
        o.pitch_ref_rad,
        o.yaw_ref_rad,
        float(o.limited),
        float(engaged),
    )


def _ts(rec: FlightRecord, t: np.ndarray) -> np.ndarray:
    return (START_US + np.round((t - rec.t0_s) * 1e6)).astype(np.uint64)


def _law_topics(rec: FlightRecord, scenario: Scenario, curve: Curve) -> list[TopicData]:
    a = np.array(rec.law, dtype=float).reshape(-1, 35)
    ts = _ts(rec, a[:, 0])
    n = len(ts)
    pos, vel, q_sp = a[:, 1:4], a[:, 4:7], a[:, 13:17]
    ones = np.ones(n, np.uint8)
    tail = {name: a[:, 23 + i] for i, name in enumerate(LAW_FIELDS)}
    thrust_body = np.column_stack([np.zeros(n), np.zeros(n), -tail["thrust_norm"]])
    law_cols: dict[str, np.ndarray] = {"timestamp": ts, **tail}
    law_cols.update(
        {
            "pos_pred_ned_m": a[:, 7:10],
            "vel_pred_ned_m_s": a[:, 10:13],
            "accel_cmd_ned_m_s2": a[:, 17:20],
            "accel_int_ned_m_s2": a[:, 20:23],
        }
    )
    fields = [("uint64_t", "timestamp")] + [
        ("bool" if k in ("limited", "engaged") else "float", k) for k in LAW_FIELDS
    ]
    fields += [
        ("float[3]", k)
        for k in ("pos_pred_ned_m", "vel_pred_ned_m_s", "accel_cmd_ned_m_s2", "accel_int_ned_m_s2")
    ]
    flat: dict[str, np.ndarray] = {}
    for k, v in law_cols.items():
        if v.ndim == 2:
            flat.update({f"{k}[{i}]": v[:, i] for i in range(v.shape[1])})
        else:
            flat[k] = v
    flat["limited"] = flat["limited"].astype(np.uint8)
    flat["engaged"] = flat["engaged"].astype(np.uint8)
    topics = [
        TopicData("trajectory_law", tuple(fields), flat),
        topic(
            "vehicle_local_position",
            {
                "timestamp": ts,
                "timestamp_sample": ts,
                "xy_valid": ones,
                "z_valid": ones,
                "v_xy_valid": ones,
                "v_z_valid": ones,
                "x": pos[:, 0],
                "y": pos[:, 1],
                "z": pos[:, 2],
                "vx": vel[:, 0],
                "vy": vel[:, 1],
                "vz": vel[:, 2],
                "z_deriv": vel[:, 2],
                "heading": tail["yaw_ref_rad"],
            },
        ),
        topic(
            "vehicle_attitude_setpoint", {"timestamp": ts, "q_d": q_sp, "thrust_body": thrust_body}
        ),
    ]
    if n:
        topics.append(_trajectory_setpoint(scenario, curve, ts, pos))
    return topics


def _trajectory_setpoint(
    scenario: Scenario, curve: Curve, ts: np.ndarray, pos: np.ndarray
) -> TopicData:
    """The nearest curve point at z_ref with v_ref along the tangent, as ``simulate`` logs it."""
    foot = curve.project(pos[:, :2])
    z_ref, v_ref = MovementField(scenario.movement).refs(foot[:, 0], foot[:, 1])
    tangent = curve.tangent(foot, curve.sigma(scenario.movement.direction))
    n = len(ts)
    return topic(
        "trajectory_setpoint",
        {
            "timestamp": ts,
            "position": np.column_stack([foot, frames.down_from_height(z_ref)]),
            "velocity": np.column_stack([tangent * v_ref[:, None], np.zeros(n)]),
            "yaw": np.full(n, math.nan),
        },
    )


def _state_topics(rec: FlightRecord) -> list[TopicData]:
    att = np.array(rec.attitude, dtype=float).reshape(-1, 5)
    st = np.array(rec.status, dtype=float).reshape(-1, 3)
    ld = np.array(rec.landed, dtype=float).reshape(-1, 2)
    nav = st[:, 1].astype(np.uint8)
    arming = np.where(st[:, 2] > 0, 2, 1).astype(np.uint8)
    return [
        topic("vehicle_attitude", {"timestamp": _ts(rec, att[:, 0]), "q": att[:, 1:5]}),
        topic(
            "vehicle_status",
            {
                "timestamp": _ts(rec, st[:, 0]),
                "nav_state": nav,
                "nav_state_user_intention": nav,
                "arming_state": arming,
            },
        ),
        topic(
            "vehicle_land_detected",
            {"timestamp": _ts(rec, ld[:, 0]), "landed": ld[:, 1].astype(np.uint8)},
        ),
    ]


def write_fly_ulog(
    path: Path, rec: FlightRecord, scenario: Scenario, curve: Curve, config_yaml: str
) -> None:
    """Write the flight's ULog at ``path`` (atomically)."""
    info: dict[str, str | int | float] = {
        "sys_name": "quadtune",
        "ver_sw": __version__,
        "sys_mcu": "fly (off-board adapter)",
        "fly_start_unix_s": rec.start_unix_s,
        "quadtune_config": config_yaml,
    }
    msgs = [(int(_ts(rec, np.array([t]))[0]), lvl, text) for t, lvl, text in rec.messages]
    write_ulog(
        path,
        _law_topics(rec, scenario, curve) + _state_topics(rec),
        start_timestamp_us=START_US,
        info=info,
        parameters=rec.parameters,
        logged_messages=msgs,
    )
