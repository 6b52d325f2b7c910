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


def write_trim_hover_log(
    path: Path, omit: tuple[str, ...] = (), duration_s: float = 20.0, extra: tuple = ()
) -> Path:
    """A steady PX4-v1.16-like hover (armed, airborne, still, 50 Hz), minus the ``omit`` topics,
    plus the ``extra`` ones (``TopicData``).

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
    topics = [t for t in topics if t.name not in omit] + list(extra)
    write_ulog(path, topics, start_timestamp_us=start, info={"sys_name": "PX4"})
    return path


#: The thesis circle (configs/thesis_circle.yaml): centre (north, east), radius, height, speed.
CIRCLE_CENTRE_M = (-0.65, 0.6)
CIRCLE_RADIUS_M = 0.4
CIRCLE_HEIGHT_M = 0.85
CIRCLE_SPEED_M_S = 0.3


def circle_lap_window(laps: int = 3) -> tuple[float, float]:
    """The commanded lap window [s] of :func:`write_px4_circle_flight`."""
    period = 2 * 3.141592653589793 * CIRCLE_RADIUS_M / CIRCLE_SPEED_M_S
    return 8.0, 8.0 + laps * period


def write_px4_circle_flight(
    path: Path,
    *,
    laps: int = 3,
    reverse: bool = False,
    inside_m: float = 0.0,
    seed: int = 0,
) -> Path:
    """A stock-PX4-like flight of the thesis circle, with take-off, laps and AUTO_LAND.

    0-2 s armed on the ground at the circle's west point; AUTO_TAKEOFF at 2 s to 0.85 m;
    OFFBOARD at 6 s holding the west point (a 5 cm offset that decays); laps commanded from
    8 s (counter-clockwise seen from above, clockwise with ``reverse``) at 0.3 m/s, flown
    ``inside_m`` inside the circle with a 1 cm ripple; then AUTO_LAND, whose z setpoint runs on
    to 2.3 m below the ground while the vehicle drifts 1.5 m east and lands. Position at 50 Hz,
    setpoints 10 Hz, attitude 100 Hz, rates and motors 200 Hz (motor 1 saturated 12-12.5 s).
    """
    import numpy as np

    from quadtune.core.frames import quat_from_euler
    from quadtune.ulog.px4_msgs import topic
    from quadtune.ulog.writer import write_ulog

    rng = np.random.default_rng(seed)
    start = 1_000_000
    t0_lap, t1_lap = circle_lap_window(laps)
    t_land = t1_lap + 1.0
    duration = t_land + 8.0
    cn, ce = CIRCLE_CENTRE_M
    omega = CIRCLE_SPEED_M_S / CIRCLE_RADIUS_M * (-1.0 if reverse else 1.0)

    def stamps(rate_hz: float) -> tuple:
        t = np.arange(0.0, duration, 1.0 / rate_hz)
        return t, (start + np.round(t * 1e6)).astype(np.uint64)

    def commanded(t: np.ndarray) -> np.ndarray:
        """Setpoint (N, 3) NED."""
        phi = np.pi + omega * np.clip(t - t0_lap, 0.0, t1_lap - t0_lap)
        out = np.column_stack(
            [
                cn + CIRCLE_RADIUS_M * np.sin(phi),
                ce + CIRCLE_RADIUS_M * np.cos(phi),
                -np.full(t.size, CIRCLE_HEIGHT_M),
            ]
        )
        climb = np.clip((t - 2.0) / 3.0, 0.0, 1.0)
        out[t < 6.0, 2] = -CIRCLE_HEIGHT_M * climb[t < 6.0]
        land = t >= t_land
        out[land, 2] = np.minimum(-CIRCLE_HEIGHT_M + 0.3 * (t[land] - t_land), 2.3)
        return out

    def flown(t: np.ndarray) -> np.ndarray:
        sp = commanded(t)
        phi = np.arctan2(sp[:, 0] - cn, sp[:, 1] - ce)
        decay = np.exp(-np.clip(t - 6.0, 0.0, None) / 0.5)
        radial = 0.05 * decay - inside_m * np.clip((t - t0_lap) / 2.0, 0.0, 1.0)
        radial = radial + 0.01 * np.sin(3 * phi) * (t >= 6.0) + rng.normal(0, 0.002, t.size)
        pos = sp.copy()
        pos[:, 0] += radial * np.sin(phi)
        pos[:, 1] += radial * np.cos(phi)
        pos[:, 2] += np.where(t >= 2.0, -0.04 * decay + 0.008 * np.sin(0.5 * t), 0.0)
        land = t >= t_land
        drop = np.clip(0.3 * (t[land] - t_land), 0.0, CIRCLE_HEIGHT_M)
        pos[land, 2] = -CIRCLE_HEIGHT_M + drop
        pos[land, 1] += 1.5 * drop / CIRCLE_HEIGHT_M
        return pos

    t_pos, ts_pos = stamps(50.0)
    pos = flown(t_pos)
    vel = np.gradient(pos, t_pos, axis=0)
    t_sp, ts_sp = stamps(10.0)
    sp = commanded(t_sp)
    sp[t_sp < 2.0] = np.nan
    t_att, ts_att = stamps(100.0)
    eul = np.column_stack([0.01 * np.sin(t_att), 0.01 * np.cos(0.7 * t_att), np.zeros(t_att.size)])
    t_fast, ts_fast = stamps(200.0)
    omega_b = 0.05 * np.column_stack([np.sin(2 * t_fast), np.cos(2 * t_fast), 0.1 * np.sin(t_fast)])
    motors = np.tile([0.45, 0.45, 0.45, 0.45], (t_fast.size, 1)) + rng.normal(
        0, 0.01, (t_fast.size, 4)
    )
    motors[(t_fast >= 12.0) & (t_fast < 12.5), 0] = 1.0
    t_slow, ts_slow = stamps(5.0)
    nav = np.full(t_slow.size, 17, np.uint8)
    nav[t_slow >= 6.0] = 14
    nav[t_slow >= t_land] = 18
    arm = np.where(t_slow < duration - 1.0, 2, 1).astype(np.uint8)
    ground = t_land + CIRCLE_HEIGHT_M / 0.3 + 0.5
    landed = ((t_slow < 2.2) | (t_slow >= ground)).astype(np.uint8)
    topics = [
        topic(
            "vehicle_local_position",
            {
                "timestamp": ts_pos,
                "x": pos[:, 0],
                "y": pos[:, 1],
                "z": pos[:, 2],
                "vx": vel[:, 0],
                "vy": vel[:, 1],
                "vz": vel[:, 2],
                "xy_valid": np.ones(t_pos.size),
                "z_valid": np.ones(t_pos.size),
            },
        ),
        topic("trajectory_setpoint", {"timestamp": ts_sp, "position": sp}),
        topic("vehicle_attitude", {"timestamp": ts_att, "q": quat_from_euler(eul)}),
        topic(
            "vehicle_attitude_setpoint",
            {
                "timestamp": ts_att,
                "q_d": quat_from_euler(eul + 0.002),
                "thrust_body": np.tile([0, 0, -0.49], (t_att.size, 1)),
            },
        ),
        topic("vehicle_angular_velocity", {"timestamp": ts_fast, "xyz": omega_b}),
        topic(
            "vehicle_rates_setpoint",
            {
                "timestamp": ts_fast,
                "roll": omega_b[:, 0] + 0.01,
                "pitch": omega_b[:, 1],
                "yaw": omega_b[:, 2],
                "thrust_body": np.tile([0, 0, -0.49], (t_fast.size, 1)),
            },
        ),
        topic(
            "vehicle_thrust_setpoint",
            {
                "timestamp": ts_fast,
                "xyz": np.column_stack(
                    [
                        np.zeros(t_fast.size),
                        np.zeros(t_fast.size),
                        -0.49 + rng.normal(0, 0.005, t_fast.size),
                    ]
                ),
            },
        ),
        topic(
            "vehicle_torque_setpoint",
            {"timestamp": ts_fast, "xyz": rng.normal(0, 0.001, (t_fast.size, 3))},
        ),
        topic(
            "actuator_motors",
            {
                "timestamp": ts_fast,
                "control": np.hstack([motors, np.full((t_fast.size, 8), np.nan)]),
            },
        ),
        topic("vehicle_status", {"timestamp": ts_slow, "arming_state": arm, "nav_state": nav}),
        topic("vehicle_land_detected", {"timestamp": ts_slow, "landed": landed}),
    ]
    write_ulog(
        path,
        topics,
        start_timestamp_us=start,
        info={"ver_sw_release": (1 << 24) | (15 << 16) | 255, "sys_name": "PX4"},
        parameters={"MPC_XY_VEL_MAX": 12.0, "MC_ROLLRATE_P": 0.15, "MPC_THR_HOVER": 0.49},
    )
    return path
