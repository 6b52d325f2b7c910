"""The PX4-like flight stack of ``quadtune sitl``, without sockets.

Tolerances: the attitude-loop lag is a phase delay fitted over whole periods of a 5 deg roll
sinusoid; with a pure P loop it would be 1/MC_ROLL_P at low frequency (0.25 s at 4), less
at 3.75 rad/s (atan(w/P)/w = 0.19 s), plus the rate loop's and the 50 ms motors' own lag.
The prototype measured 0.23-0.26 s on PX4's SIH at MC_ROLL_P = 4, so the band is 0.19-0.28 s.
Time: about 6 s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadtune.config import load_config
from quadtune.core import frames
from quadtune.core.params import Px4
from quadtune.px4 import rules
from quadtune.sim.px4 import commander as cm
from quadtune.sim.px4.attitude import AttitudeControl
from quadtune.sim.px4.estimator import IDEAL, SIH_EKF2, EstimatorModel
from quadtune.sim.px4.position import PositionControl, Setpoint, limit_tilt
from quadtune.sim.px4.vehicle import AttitudeTarget, Px4Vehicle


def vehicle(
    *overrides: str,
    estimator: EstimatorModel = IDEAL,
    setup: rules.Setup = rules.RUN_SIH_DEFAULT,
    seed: int = 0,
) -> Px4Vehicle:
    """The stand-in's vehicle; the ideal estimate unless asked (these tests check the physics)."""
    return Px4Vehicle(
        load_config("configs/sih_circle.yaml", overrides), estimator=estimator, setup=setup,
        seed=seed,
    )  # fmt: skip


def fly_to_hold(v: Px4Vehicle, height_m: float = 1.0, until_s: float = 4.0) -> None:
    assert v.cmd.arm(v.t_s, True, False, "test") == cm.ACCEPTED
    assert v.takeoff(height_m, "test") == cm.ACCEPTED
    while v.t_s < until_s:
        v.tick()
    assert v.cmd.nav_state == cm.NAV_AUTO_LOITER and not v.cmd.landed


def run(v: Px4Vehicle, seconds: float, each=None) -> None:
    end = v.t_s + seconds
    while v.t_s < end - 1e-9:
        if each is not None:
            each(v)
        v.tick()


def roll_lag_s(roll_p: float, omega_rad_s: float, cycles: int = 3) -> float:
    """Phase delay / omega of the roll response to a 5 deg roll sinusoid in OFFBOARD."""
    v = vehicle(f"sitl.px4.MC_ROLL_P={roll_p}")
    fly_to_hold(v)
    amp = math.radians(5.0)
    t0 = [0.0]

    def send(v: Px4Vehicle) -> None:
        r = amp * math.sin(omega_rad_s * (v.t_s - t0[0]))
        q = tuple(frames.quat_from_euler([r, 0.0, 0.0]))
        v.set_attitude_target(
            AttitudeTarget(q, (None, None, None), v.hover_thrust_true / math.cos(r))
        )  # type: ignore[arg-type]

    run(v, 1.2, send)  # stream before asking, as PX4 wants
    assert v.cmd.set_mode(v.t_s, cm.NAV_OFFBOARD, "test") == cm.ACCEPTED
    t0[0] = v.t_s
    period = 2 * math.pi / omega_rad_s
    run(v, period, send)  # let the start transient pass
    ts, roll = [], []
    while v.t_s - t0[0] < (cycles + 1) * period:
        send(v)
        v.tick()
        ts.append(v.t_s - t0[0])
        roll.append(frames.euler_from_quat_s(*v.q_ned_frd)[0])
    t = np.array(ts)
    a, b, _ = np.linalg.lstsq(
        np.column_stack([np.sin(omega_rad_s * t), np.cos(omega_rad_s * t), np.ones_like(t)]),
        np.array(roll), rcond=None,
    )[0]  # fmt: skip
    return math.atan2(-b, a) / omega_rad_s


def test_attitude_loop_lag_like_px4_sih():
    lag4 = roll_lag_s(4.0, 3.75)
    lag65 = roll_lag_s(6.5, 3.75)
    assert 0.19 <= lag4 <= 0.28
    assert 0.10 <= lag65 < lag4 - 0.05  # the default gain is faster


def test_attitude_p_loop_matches_px4_for_small_errors():
    p = Px4()
    att = AttitudeControl(p)
    level = np.array([1.0, 0.0, 0.0, 0.0])
    assert np.allclose(att.update(level, level), 0.0)
    e = math.radians(2.0)
    roll = att.update(level, frames.quat_from_euler([e, 0.0, 0.0]))
    assert roll[0] == pytest.approx(p.MC_ROLL_P * 2 * math.sin(e / 2), rel=1e-9)
    yaw = att.update(level, frames.quat_from_euler([0.0, 0.0, e]))
    # the yaw gain is divided by MC_YAW_WEIGHT and the yaw error scaled by it: net MC_YAW_P
    assert yaw[2] == pytest.approx(p.MC_YAW_P * e, rel=1e-3)
    big = att.update(level, frames.quat_from_euler([math.radians(80), 0.0, 0.0]))
    assert big[0] == pytest.approx(math.radians(p.MC_ROLLRATE_MAX))  # clipped


def test_position_control_hovers_and_limits_tilt():
    p = Px4()
    pc = PositionControl(p)
    z = np.zeros(3)
    thr = pc.update(z, z, z, Setpoint(z.copy(), z.copy()), 0.02, p.MPC_Z_VEL_MAX_UP)
    assert np.allclose(thr, [0.0, 0.0, -p.MPC_THR_HOVER])
    far = Setpoint(np.array([100.0, 0.0, 0.0]), np.full(3, np.nan))
    thr = pc.update(z, z, z, far, 0.02, p.MPC_Z_VEL_MAX_UP)
    tilt = math.degrees(math.atan2(math.hypot(thr[0], thr[1]), -thr[2]))
    assert tilt <= p.MPC_TILTMAX_AIR + 1e-6 and thr[0] > 0
    assert np.allclose(limit_tilt(np.array([0.0, 0.0, 1.0]), 0.1), [0, 0, 1])


def test_offboard_needs_a_stream_and_fails_over_to_posctl():
    v = vehicle()
    fly_to_hold(v)
    hold = Setpoint(v.pos_ned_m.copy(), np.zeros(3))
    assert v.cmd.set_mode(v.t_s, cm.NAV_OFFBOARD, "test") == cm.TEMPORARILY_REJECTED
    run(v, 0.9, lambda v: v.set_position_target(hold))
    assert v.cmd.set_mode(v.t_s, cm.NAV_OFFBOARD, "test") == cm.TEMPORARILY_REJECTED  # < 1 s
    run(v, 0.2, lambda v: v.set_position_target(hold))
    assert v.cmd.set_mode(v.t_s, cm.NAV_OFFBOARD, "test") == cm.ACCEPTED
    last = v.t_s
    run(v, 0.99)
    assert v.cmd.nav_state == cm.NAV_OFFBOARD
    run(v, 0.05)
    assert v.cmd.nav_state == cm.NAV_POSCTL  # COM_OBL_RC_ACT 0, as PX4 SITL SIH fails over
    assert v.cmd.intended == cm.NAV_OFFBOARD
    lost = [e for e in v.cmd.events if "lost" in e.text][0]
    assert lost.t_s - last == pytest.approx(v.p.COM_OF_LOSS_T, abs=2 * v.dt_s)
    assert v.cmd.arm(v.t_s, False, False, "test") == cm.DENIED  # in the air
    assert v.cmd.armed
    run(v, 1.2, lambda v: v.set_position_target(hold))  # setpoints resume: PX4 goes back
    assert v.cmd.nav_state == cm.NAV_OFFBOARD


def test_modes_available_as_on_px4_sitl_sih():
    v = vehicle()
    assert v.cmd.nav_state == cm.NAV_AUTO_LOITER  # PX4 boots in HOLD
    assert v.cmd.set_mode(v.t_s, cm.NAV_POSCTL, "test") == cm.ACCEPTED  # disarmed: any
    assert v.cmd.set_mode(v.t_s, cm.NAV_OFFBOARD, "test") == cm.ACCEPTED  # even unstreamed
    assert v.cmd.arm(v.t_s, True, False, "test") == cm.DENIED  # but not armed so
    assert v.cmd.set_mode(v.t_s, cm.NAV_AUTO_LOITER, "test") == cm.ACCEPTED
    fly_to_hold(v)
    for nav in (cm.NAV_AUTO_LOITER, cm.NAV_POSCTL, cm.NAV_ALTCTL):
        v.cmd.set_mode(v.t_s, cm.NAV_AUTO_LAND, "test")
        assert v.cmd.set_mode(v.t_s, nav, "test") == cm.TEMPORARILY_REJECTED
        assert v.cmd.nav_state == cm.NAV_AUTO_LAND
    stock = vehicle(setup=rules.RUN_SIH_STOCK)
    fly_to_hold(stock)
    stock.cmd.set_mode(stock.t_s, cm.NAV_AUTO_LAND, "test")
    assert stock.cmd.set_mode(stock.t_s, cm.NAV_AUTO_LOITER, "test") == cm.ACCEPTED
    assert stock.cmd.set_mode(stock.t_s, cm.NAV_POSCTL, "test") == cm.TEMPORARILY_REJECTED


def test_posctl_in_flight_needs_manual_control_as_com_rc_in_mode_admits():
    v = vehicle()
    fly_to_hold(v)
    v.cmd.note_manual_control(v.t_s)  # MAVLink MANUAL_CONTROL; COM_RC_IN_MODE 1 admits it
    assert v.cmd.set_mode(v.t_s, cm.NAV_POSCTL, "test") == cm.ACCEPTED
    run(v, 0.6)  # the stream stopped: lost after 0.5 s
    v.cmd.set_mode(v.t_s, cm.NAV_AUTO_LAND, "test")
    assert v.cmd.set_mode(v.t_s, cm.NAV_ALTCTL, "test") == cm.TEMPORARILY_REJECTED
    rc = vehicle("sitl.px4.COM_RC_IN_MODE=0", setup=rules.Setup(manual_control=True))
    fly_to_hold(rc)
    assert rc.cmd.set_mode(rc.t_s, cm.NAV_POSCTL, "test") == cm.ACCEPTED


def test_after_land_and_disarm_the_intended_mode_is_offboard_again():
    v = vehicle()
    sp = Setpoint(np.array([v.x[0], v.x[1], -1.0]), np.zeros(3))
    run(v, 1.2, lambda v: v.set_position_target(sp))
    assert v.cmd.set_mode(v.t_s, cm.NAV_OFFBOARD, "test") == cm.ACCEPTED
    assert v.cmd.arm(v.t_s, True, False, "test") == cm.ACCEPTED
    run(v, 4.0, lambda v: v.set_position_target(sp))
    assert not v.cmd.landed
    assert v.cmd.set_mode(v.t_s, cm.NAV_AUTO_LAND, "test") == cm.ACCEPTED
    run(v, 8.0)
    assert not v.cmd.armed and v.cmd.nav_state == cm.NAV_OFFBOARD  # as PX4 reads it


def test_estimate_wanders_like_ekf2_on_sih_and_is_seeded():
    def hover_errors(seed: int) -> np.ndarray:
        v = vehicle(estimator=SIH_EKF2, seed=seed)
        fly_to_hold(v)
        errs = []
        for _ in range(int(30.0 / v.dt_s)):
            v.tick()
            errs.append(v.est_pos_ned_m - v.pos_ned_m)
        return np.array(errs)

    e = hover_errors(1)
    assert np.array_equal(e, hover_errors(1))
    assert not np.array_equal(e, hover_errors(2))
    horiz_rms = float(np.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2)))
    # PX4 SITL SIH (default EKF2), armed: 0.15-0.26 m horizontal RMS against its truth
    assert 0.1 < horiz_rms < 0.3  # the take-off offset (0.2 m) and the wander
    assert float(np.std(np.diff(e[:, 0]))) < 0.02  # a wander, not white noise


def test_hover_thrust_mismatch_and_drag_appear_as_on_sih():
    v = vehicle()
    fly_to_hold(v)
    z0 = float(v.x[2])
    q = tuple(v.q_ned_frd)
    att = AttitudeTarget(q, (None, None, None), v.p.MPC_THR_HOVER)  # type: ignore[arg-type]
    run(v, 1.2, lambda v: v.set_attitude_target(att))
    assert v.cmd.set_mode(v.t_s, cm.NAV_OFFBOARD, "test") == cm.ACCEPTED
    run(v, 2.0, lambda v: v.set_attitude_target(att))
    climb = z0 - float(v.x[2])
    # 0.5 of 20 N against 9.807 N: a = 0.193 m/s^2 up, with drag k/m = 1/s the climb is
    # a (t - 1 + exp(-t)) = 0.22 m at t = 2 s; 20 % for the motors' lag and the start
    a = v.p.MPC_THR_HOVER * v.mixer.max_thrust_n / v.scenario.vehicle.mass_kg - 9.80665
    assert climb == pytest.approx(a * (2.0 - 1.0 + math.exp(-2.0)), rel=0.2)
    # and the stock controller holds a velocity against the 1 N s/m drag
    v2 = vehicle()
    fly_to_hold(v2)
    vel = Setpoint(np.array([np.nan, np.nan, v2.x[2]]), np.array([1.0, 0.0, np.nan]))
    run(v2, 1.2, lambda v: v.set_position_target(vel))
    assert v2.cmd.set_mode(v2.t_s, cm.NAV_OFFBOARD, "test") == cm.ACCEPTED
    run(v2, 4.0, lambda v: v.set_position_target(vel))
    assert 0.7 < v2.vel_ned_m_s[0] < 0.95  # P alone: 1.8 / (1.8 + 1) of it; I is slow (0.4)
    run(v2, 16.0, lambda v: v.set_position_target(vel))
    # s^2 + (1.8 + 1) s + 0.4: the slow pole is 0.15/s, so 20 s leave about 5 % of the gap
    assert 0.93 < v2.vel_ned_m_s[0] < 1.0


def test_land_and_disarm_by_itself():
    v = vehicle()
    fly_to_hold(v)
    assert v.cmd.set_mode(v.t_s, cm.NAV_AUTO_LAND, "test") == cm.ACCEPTED
    run(v, 8.0)
    assert v.cmd.landed and not v.cmd.armed and v.x[2] == 0.0
    texts = [e.text for e in v.cmd.events]
    assert texts[-3:-1] == ["landing detected", "disarmed after landing"]
    assert v.cmd.nav_state == cm.NAV_AUTO_LOITER  # the mode intended before AUTO_LAND


def test_message_routing_between_links_is_px4s():
    from types import SimpleNamespace as Msg

    from quadtune.mavlink.sitl_link import routing

    assert routing(Msg(), 1, 1) == (True, True)  # broadcast (HEARTBEAT, STATUSTEXT)
    assert routing(Msg(target_system=0, target_component=0), 1, 1) == (True, True)
    assert routing(Msg(target_system=1, target_component=1), 1, 1) == (False, True)
    assert routing(Msg(target_system=1, target_component=0), 1, 1) == (True, True)
    assert routing(Msg(target_system=1, target_component=191), 1, 1) == (True, False)
    assert routing(Msg(target_system=2, target_component=1), 1, 1) == (True, False)
