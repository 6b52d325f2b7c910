"""Synthetic PX4-like flights written with quadtune's own ULog writer (known answers)."""

from __future__ import annotations

from pathlib import Path


def write_synthetic_flight(
    path: Path,
    *,
    duration_s: float = 30.0,
    offset_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    armed_s: tuple[float, float] | None = (1.0, 29.0),
    airborne_s: tuple[float, float] | None = (2.0, 28.0),
    att_error_deg: tuple[float, float, float] = (0.0, 0.0, 0.0),
    yaw_deg: float = 0.0,
    velocity_ned_m_s: tuple[float, float, float] = (0.1, -0.05, 0.0),
    setpoint_s: tuple[float, float] | None = None,
    omit: tuple[str, ...] = (),
    extra: tuple = (),
    nav_states: tuple[tuple[float, int], ...] = ((0.0, 2), (10.0, 14)),
    seed: int = 0,
) -> Path:
    """A PX4-v1.16-like flight written with quadtune's ULog writer.

    The setpoint moves linearly (``velocity_ned_m_s``, from (1, 2, -3) m) and the position is the
    setpoint plus ``offset_ned_m`` at every local-position sample (50 Hz), so the interpolated
    setpoint is exact. The attitude setpoint is the actual attitude plus ``att_error_deg``.
    States change at the given times; the log starts at 1 s boot time.
    """
    import numpy as np

    from quadtune.core.frames import quat_from_euler
    from quadtune.ulog.px4_msgs import topic
    from quadtune.ulog.writer import write_ulog

    rng = np.random.default_rng(seed)
    start = 1_000_000

    def ts(rate_hz: float, t0: float = 0.0, t1: float = duration_s) -> tuple:
        t = np.arange(t0, t1, 1.0 / rate_hz)
        return t, (start + np.round(t * 1e6)).astype(np.uint64)

    v = np.asarray(velocity_ned_m_s)
    p0 = np.array([1.0, 2.0, -3.0])
    topics = []
    t_sp, ts_sp = ts(10.0, *(setpoint_s or (0.0, duration_s)))
    sp = p0 + t_sp[:, None] * v
    topics.append(
        topic(
            "trajectory_setpoint",
            {"timestamp": ts_sp, "position": sp, "velocity": np.tile(v, (t_sp.size, 1))},
        )
    )
    t_pos, ts_pos = ts(50.0)
    pos = p0 + t_pos[:, None] * v + np.asarray(offset_ned_m)
    topics.append(
        topic(
            "vehicle_local_position",
            {
                "timestamp": ts_pos,
                "x": pos[:, 0],
                "y": pos[:, 1],
                "z": pos[:, 2],
                "vx": np.full(t_pos.size, v[0]),
                "vy": np.full(t_pos.size, v[1]),
                "vz": np.full(t_pos.size, v[2]),
                "xy_valid": np.ones(t_pos.size),
                "z_valid": np.ones(t_pos.size),
            },
        )
    )
    t_att, ts_att = ts(100.0)
    eul = np.column_stack(
        [0.01 * np.sin(t_att), 0.01 * np.cos(0.7 * t_att), np.full(t_att.size, np.radians(yaw_deg))]
    ) + rng.normal(0, 1e-4, (t_att.size, 3))
    eul_sp = eul + np.radians(att_error_deg)
    topics.append(topic("vehicle_attitude", {"timestamp": ts_att, "q": quat_from_euler(eul)}))
    topics.append(
        topic(
            "vehicle_attitude_setpoint",
            {
                "timestamp": ts_att,
                "q_d": quat_from_euler(eul_sp),
                "thrust_body": np.tile([0, 0, -0.5], (t_att.size, 1)),
            },
        )
    )
    t_fast, ts_fast = ts(200.0)
    topics.append(
        topic(
            "vehicle_angular_velocity",
            {"timestamp": ts_fast, "xyz": rng.normal(0, 0.01, (t_fast.size, 3))},
        )
    )
    topics.append(
        topic(
            "vehicle_thrust_setpoint",
            {
                "timestamp": ts_fast,
                "xyz": np.column_stack(
                    [
                        np.zeros(t_fast.size),
                        np.zeros(t_fast.size),
                        -0.5 + rng.normal(0, 0.002, t_fast.size),
                    ]
                ),
            },
        )
    )
    topics.append(
        topic(
            "vehicle_torque_setpoint",
            {
                "timestamp": ts_fast,
                "xyz": rng.normal(0, 0.001, (t_fast.size, 3)) + [0.002, -0.02, 0.0],
            },
        )
    )
    t_slow, ts_slow = ts(2.0)
    arm = np.ones(t_slow.size, np.uint8)
    if armed_s is not None:
        arm[(t_slow >= armed_s[0]) & (t_slow < armed_s[1])] = 2
    nav = np.zeros(t_slow.size, np.uint8)
    for t_change, value in nav_states:
        nav[t_slow >= t_change] = value
    topics.append(
        topic("vehicle_status", {"timestamp": ts_slow, "arming_state": arm, "nav_state": nav})
    )
    landed = np.ones(t_slow.size, np.uint8)
    if airborne_s is not None:
        landed[(t_slow >= airborne_s[0]) & (t_slow < airborne_s[1])] = 0
    topics.append(topic("vehicle_land_detected", {"timestamp": ts_slow, "landed": landed}))
    topics = [t for t in topics if t.name not in omit] + list(extra)
    write_ulog(
        path,
        topics,
        start_timestamp_us=start,
        info={"ver_sw_release": (1 << 24) | (16 << 16) | 255, "sys_name": "PX4"},
    )
    return path


def write_trim_hover_log(path: Path, omit: tuple[str, ...] = (), duration_s: float = 20.0) -> Path:
    """A steady PX4-v1.16-like hover (armed, airborne, still, 50 Hz), minus the ``omit`` topics.

    The attitude reference is 0.01 rad above the actual pitch and the torque setpoint averages
    (0, 0.01, 0), so method A and method B both have a known answer.
    """
    import numpy as np

    from quadtune.core.frames import quat_from_euler
    from quadtune.ulog.px4_msgs import topic
    from quadtune.ulog.writer import write_ulog

    rng = np.random.default_rng(0)
    start = 1_000_000

    def stamps(rate_hz: float) -> tuple:
        t = np.arange(0.0, duration_s, 1.0 / rate_hz)
        return t, (start + np.round(t * 1e6)).astype(np.uint64)

    t50, ts50 = stamps(50.0)
    n = t50.size
    eul = rng.normal(0.0, 1e-3, (n, 3))
    topics = [
        topic(
            "vehicle_local_position",
            {"timestamp": ts50, "z": np.full(n, -1.0), "xy_valid": np.ones(n, np.uint8)},
        ),
        topic("vehicle_attitude", {"timestamp": ts50, "q": quat_from_euler(eul)}),
        topic(
            "vehicle_attitude_setpoint",
            {"timestamp": ts50, "q_d": quat_from_euler(eul + [0.0, 0.01, 0.0])},
        ),
        topic("vehicle_angular_velocity", {"timestamp": ts50, "xyz": rng.normal(0, 1e-3, (n, 3))}),
        topic("vehicle_thrust_setpoint", {"timestamp": ts50, "xyz": np.tile([0, 0, -0.4], (n, 1))}),
        topic(
            "vehicle_torque_setpoint",
            {"timestamp": ts50, "xyz": rng.normal(0, 1e-3, (n, 3)) + [0.0, 0.01, 0.0]},
        ),
    ]
    t2, ts2 = stamps(2.0)
    topics.append(
        topic("vehicle_status", {"timestamp": ts2, "arming_state": np.full(t2.size, 2, np.uint8)})
    )
    topics.append(topic("vehicle_land_detected", {"timestamp": ts2}))
    topics = [t for t in topics if t.name not in omit]
    write_ulog(path, topics, start_timestamp_us=start, info={"sys_name": "PX4"})
    return path
