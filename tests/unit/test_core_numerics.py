"""Core numerics: closed-form transients, mixer, frames, trajectory derivatives, model agreement."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadtune.config import build_scenario
from quadtune.core import frames, transient
from quadtune.core.mixer import Mixer, effectiveness
from quadtune.core.params import Trajectory, Vehicle
from quadtune.core.trajectory import build_curve
from quadtune.sim.metrics import deviations, guaranteed
from quadtune.sim.simulate import simulate

angles = st.floats(-math.pi + 1e-3, math.pi - 1e-3)
pitches = st.floats(-1.5, 1.5)


# --- closed-form transients ----------------------------------------------------------------------


def _exact_transient(t: float, x0: float, xd0: float, k: float, a: float) -> float:
    """Reference value with exact rational arithmetic for the difference quotient."""
    s0 = xd0 + k * x0
    if a == k:
        return (x0 + s0 * t) * math.exp(-k * t)
    # (e^{-kt} - e^{-at}) / (a - k) = e^{-kt} * sum_{n>=1} (-(a-k) t)^n / n! * (-1) / (a - k)
    eps = Fraction(a) - Fraction(k)
    term, total = Fraction(t), Fraction(0)
    for n in range(1, 40):
        total += term
        term *= -eps * Fraction(t) / (n + 1)
    return math.exp(-k * t) * (x0 + s0 * float(total))


@pytest.mark.parametrize("k, alpha", [(2.06, 2.07), (1.3, 1.31), (2.0, 2.0), (2.0, 2.0 + 1e-13)])
def test_closed_form_is_accurate_near_alpha_equal_k(k: float, alpha: float) -> None:
    t = np.linspace(0.0, 10.0, 51)
    got = transient.second_order(t, 0.3, -0.1, k, alpha)
    want = np.array([_exact_transient(float(v), 0.3, -0.1, k, alpha) for v in t])
    # relative 1e-12: the naive quotient loses ~|log10(alpha - k)| digits and fails this
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)


def test_closed_form_rate_is_the_derivative() -> None:
    t = np.linspace(0.0, 5.0, 2001)
    x = transient.second_order(t, 0.2, 0.05, 2.06, 2.07)
    rate = transient.second_order_rate(t, 0.2, 0.05, 2.06, 2.07)
    np.testing.assert_allclose(np.gradient(x, t)[1:-1], rate[1:-1], atol=1e-5)


@pytest.mark.parametrize("gains", [{}, {"k_f": 2.0, "alpha_f": 2.0, "k_z": 1.5, "alpha_z": 1.5}])
def test_ideal_inner_loop_reproduces_the_closed_forms(gains: dict) -> None:
    """With the commanded acceleration exact, F, Z, V follow docs/control-law.md section 5."""
    s = build_scenario(
        {
            "gains": gains,
            "simulation": {
                "model": "ideal",
                "duration_s": 6.0,
                "dt_s": 0.002,
                "log_rate_hz": 50.0,
                "control_rate_hz": 50.0,
            },
            "initial": {"pos_ned_m": [-0.65, 0.0, -0.5], "vel_ned_m_s": [0.05, 0.1, 0.0]},
        }
    )
    r = simulate(s)
    actual = deviations(r)
    want = guaranteed(r, actual["t_s"])
    # RK4 at 2 ms: global error ~1e-9 on these scales; float32 logging adds ~6e-8 m
    for key in ("F", "Z", "V"):
        np.testing.assert_allclose(actual[key], want[key], atol=2e-6, err_msg=key)


# --- mixer ----------------------------------------------------------------


def test_mixer_px4_signs() -> None:
    """PX4 quad-X: rotor 1 front-right CCW, 2 rear-left CCW, 3 front-left CW, 4 rear-right CW."""
    b = effectiveness(Vehicle())
    # positive roll torque (right side down) needs the left rotors (2, 3) up
    assert b[0, 1] > 0 and b[0, 2] > 0 and b[0, 0] < 0 and b[0, 3] < 0
    # positive pitch torque (nose up) needs the front rotors (1, 3) up
    assert b[1, 0] > 0 and b[1, 2] > 0 and b[1, 1] < 0 and b[1, 3] < 0
    # CCW rotors (1, 2) yaw the body positively (clockwise from above, FRD z down)
    assert b[2, 0] > 0 and b[2, 1] > 0 and b[2, 2] < 0 and b[2, 3] < 0


@settings(max_examples=200, deadline=None)
@given(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-0.05, 0.05), st.floats(6.0, 18.0))
def test_mixer_round_trip_when_unsaturated(tx: float, ty: float, tz: float, thrust: float) -> None:
    mixer = Mixer(Vehicle())
    motors, saturated = mixer.mix(tx, ty, tz, thrust)
    if not saturated:
        np.testing.assert_allclose(mixer.wrench(motors), [tx, ty, tz, thrust], atol=1e-9)
    assert all(0.0 <= m <= mixer.f_max_n for m in motors)


@settings(max_examples=200, deadline=None)
@given(st.floats(-3, 3), st.floats(-3, 3), st.floats(-1, 1), st.floats(0.0, 30.0))
def test_mixer_saturation_drops_yaw_before_roll_pitch(
    tx: float, ty: float, tz: float, thrust: float
) -> None:
    mixer = Mixer(Vehicle())
    motors, _ = mixer.mix(tx, ty, tz, thrust)
    w = mixer.wrench(motors)
    assert all(-1e-12 <= m <= mixer.f_max_n + 1e-12 for m in motors)
    # roll/pitch keep their direction (scaled, never rotated) and yaw never flips sign
    if abs(tx) + abs(ty) > 1e-9:
        cross = w[0] * ty - w[1] * tx
        assert abs(cross) <= 1e-9 * max(1.0, abs(tx) + abs(ty))
    assert w[2] * tz >= -1e-12


# --- frames ----------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(angles, pitches, angles)
def test_euler_quaternion_round_trip(roll: float, pitch: float, yaw: float) -> None:
    e = np.array([roll, pitch, yaw])
    q = frames.quat_from_euler(e)
    np.testing.assert_allclose(frames.euler_from_quat(q), e, atol=1e-9)
    np.testing.assert_allclose(frames.euler_from_quat_s(*q), e, atol=1e-9)
    np.testing.assert_allclose(
        frames.quat_from_dcm(frames.dcm_from_quat(q)), frames.quat_normalize(q), atol=1e-9
    )


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-100, 100), min_size=3, max_size=3), angles, pitches, angles)
def test_scalar_body_rotations_match_the_matrix_both_ways(
    v: list, roll: float, pitch: float, yaw: float
) -> None:
    q = tuple(float(c) for c in frames.quat_from_euler([roll, pitch, yaw]))
    r = frames.dcm_from_quat(q)
    ned = frames.ned_from_frd_s(q, tuple(v))  # type: ignore[arg-type]
    np.testing.assert_allclose(ned, r @ np.array(v), atol=1e-9)
    np.testing.assert_allclose(frames.frd_from_ned_s(q, tuple(v)), r.T @ np.array(v), atol=1e-9)  # type: ignore[arg-type]
    np.testing.assert_allclose(frames.frd_from_ned_s(q, ned), v, atol=1e-9)  # type: ignore[arg-type]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-100, 100), min_size=3, max_size=3), angles, pitches)
def test_vector_frame_round_trips(v: list, roll: float, pitch: float) -> None:
    a = np.array(v)
    np.testing.assert_allclose(frames.ned_from_nwu(frames.nwu_from_ned(a)), a)
    np.testing.assert_allclose(frames.ned_from_enu(frames.enu_from_ned(a)), a)
    np.testing.assert_allclose(frames.height_from_down(frames.down_from_height(a)), a)
    e = np.array([roll, pitch, 0.3])
    rates = frames.euler_rates_from_body_rates(e, a)
    np.testing.assert_allclose(
        frames.body_rates_from_euler_rates(e, rates),
        a,
        atol=1e-7 * (1 + abs(a).max()) / math.cos(pitch) ** 2,
    )


def test_thesis_frame_matches_ned_dynamics() -> None:
    """The thesis's z-up thrust direction, mapped through the NWU conversion, is PX4's -R e3."""
    e_ned = np.array([0.2, -0.3, 1.1])
    r, p, y = frames.euler_nwu_from_ned(e_ned)
    thesis_acc = np.array(
        [
            math.sin(y) * math.sin(r) + math.cos(y) * math.cos(r) * math.sin(p),
            -math.cos(y) * math.sin(r) + math.sin(y) * math.cos(r) * math.sin(p),
            math.cos(r) * math.cos(p),
        ]
    )
    ned_acc = -frames.dcm_from_quat(frames.quat_from_euler(e_ned))[:, 2]
    np.testing.assert_allclose(frames.ned_from_nwu(thesis_acc), ned_acc, atol=1e-12)


def test_euler_from_real_px4_quaternions(ulog_samples) -> None:
    """PX4 v1.8 logs roll/pitch/yaw_body next to q_d: our conversion must agree, both ways."""
    from pyulog import ULog

    u = ULog(
        str(ulog_samples / "px4v1.8dev_sitl_quad_posctl_hover_old_actuator_controls.ulg"),
        ["vehicle_attitude_setpoint"],
    )
    d = u.get_dataset("vehicle_attitude_setpoint").data
    q = np.column_stack([d[f"q_d[{i}]"] for i in range(4)]).astype(float)
    ok = np.linalg.norm(q, axis=1) > 0.5
    euler = np.column_stack([d["roll_body"], d["pitch_body"], d["yaw_body"]]).astype(float)[ok]
    got = frames.euler_from_quat(q[ok])
    err = frames.wrap_pi(got - euler)
    assert np.abs(err).max() < 1e-5  # float32 storage of both
    back = frames.quat_from_euler(euler)
    dots = np.abs((back * q[ok] / np.linalg.norm(q[ok], axis=1, keepdims=True)).sum(axis=1))
    assert dots.min() > 1 - 1e-6


def test_local_position_is_ned_in_real_logs(ulog_samples) -> None:
    """In PX4's NED, z decreases while climbing: vz integrates to z, and heights = -z."""
    from pyulog import ULog

    u = ULog(
        str(ulog_samples / "px4v1.15dev_sitl_quad_takeoff_loiter_rtl.ulg"),
        ["vehicle_local_position"],
    )
    d = u.get_dataset("vehicle_local_position").data
    t = d["timestamp"].astype(np.int64) / 1e6
    z = d["z"].astype(float)
    dz_dt = np.diff(z) / np.diff(t)
    vz_mid = 0.5 * (d["vz"][1:] + d["vz"][:-1])
    # vz is the rate of z (same axis, same sign): strongly positively correlated
    assert np.corrcoef(dz_dt, vz_mid)[0, 1] > 0.9
    assert frames.height_from_down(z).max() > 2.0  # climbs to about 2.2 m


# --- trajectory ----------------------------------------------------------------

SHAPES = [
    Trajectory(),
    Trajectory(form="squared"),
    Trajectory(shape="ellipse", rotation_deg=25.0),
    Trajectory(shape="superellipse", semi_axes_m=(1.0, 0.7), exponent=4.0),
    Trajectory(shape="line", heading_deg=30.0),
    Trajectory(shape="expression", expression="sin(x) + y**2 - 1 + 0.1*exp(x/3)"),
]


@pytest.mark.parametrize("spec", SHAPES, ids=lambda s: f"{s.shape}-{s.form}")
def test_trajectory_derivatives_match_finite_differences(spec: Trajectory) -> None:
    c = build_curve(spec)
    rng = np.random.default_rng(3)
    pts = c.points_m[rng.integers(0, len(c.points_m), 20)] + rng.normal(0, 0.05, (20, 2))
    h = 1e-5
    for x, y in pts:
        f, fx, fy, fxx, fxy, fyy = c.eval_s(x, y)
        fd = lambda i, dx, dy, x=x, y=y: c.eval_s(x + dx, y + dy)[i]  # noqa: E731
        # central differences: O(h^2) truncation, O(eps/h) rounding -> 1e-6 relative
        assert fx == pytest.approx((fd(0, h, 0) - fd(0, -h, 0)) / (2 * h), rel=1e-6, abs=1e-6)
        assert fy == pytest.approx((fd(0, 0, h) - fd(0, 0, -h)) / (2 * h), rel=1e-6, abs=1e-6)
        assert fxx == pytest.approx((fd(1, h, 0) - fd(1, -h, 0)) / (2 * h), rel=1e-5, abs=1e-5)
        assert fxy == pytest.approx((fd(1, 0, h) - fd(1, 0, -h)) / (2 * h), rel=1e-5, abs=1e-5)
        assert fyy == pytest.approx((fd(2, 0, h) - fd(2, 0, -h)) / (2 * h), rel=1e-5, abs=1e-5)
        assert c.eval(np.array([x]), np.array([y]))[:, 0] == pytest.approx(
            [f, fx, fy, fxx, fxy, fyy]
        )


def test_circle_distance_is_exact() -> None:
    c = build_curve(Trajectory(form="squared"))
    p = np.random.default_rng(0).uniform(-2, 2, (500, 2))
    r = np.hypot(p[:, 0] + 0.65, p[:, 1] - 0.6)
    keep = r > 0.05
    np.testing.assert_allclose(c.distance_m(p[keep]), np.abs(r - 0.4)[keep], atol=1e-12)


def test_direction_of_travel_is_as_seen_from_above() -> None:
    for spec in (
        Trajectory(),
        Trajectory(shape="expression", expression="0.16 - (x+0.65)**2 - (y-0.6)**2"),
    ):
        c = build_curve(spec)
        north_point = np.array([[-0.25, 0.6]])  # the circle's northmost point
        t = c.tangent(north_point, c.sigma("ccw"))[0]
        # counter-clockwise seen from above (north up, east right): at the top, move west
        assert t[1] == pytest.approx(-1.0)


# --- model agreement ----------------------------------------------------------------


def test_thesis_model_agrees_with_rigid_body_near_hover() -> None:
    """A gentle 5 cm, 10 cm/s manoeuvre near hover: the two plants stay within 5 mm.

    The difference comes from the rigid body's motor lag (30 ms) and Euler-rate vs body-rate
    kinematics, both second order near hover; 5 mm is ~10 % of the manoeuvre.
    """
    base = {
        "trajectory": {"shape": "line", "heading_deg": 0.0, "point_m": [0.0, 0.05]},
        "movement": {"z_ref_m": 1.0, "v_ref_m_s": 0.1},
        "initial": {"pos_ned_m": [0.0, 0.0, -1.0]},
        "simulation": {"duration_s": 8.0, "log_rate_hz": 50.0},
    }
    runs = {}
    for model in ("thesis", "rigid_body"):
        base["simulation"]["model"] = model
        runs[model] = simulate(build_scenario(base)).log
    diff = np.abs(runs["thesis"]["pos_ned_m"] - runs["rigid_body"]["pos_ned_m"])
    assert diff.max() < 5e-3
    att = np.abs(
        frames.euler_from_quat(runs["thesis"]["q_ned_frd"])
        - frames.euler_from_quat(runs["rigid_body"]["q_ned_frd"])
    )
    assert math.degrees(att[:, :2].max()) < 0.5


# --- movement, limits, yaw, baseline --------------------------------------------------


def test_regions_are_piecewise_constant_and_the_first_match_wins() -> None:
    from quadtune.core.movement import MovementField
    from quadtune.core.params import Movement, Region

    m = Movement(
        z_ref_m=1.0,
        v_ref_m_s=0.5,
        regions=(
            Region(kind="polygon", vertices_m=((0, 0), (2, 0), (0, 2)), z_ref_m=2.0),
            Region(kind="halfplane", normal=(0.0, 1.0), offset_m=0.0, v_ref_m_s=0.1),
            Region(kind="box", box_m=(-5, -4, -5, -4), z_ref_m=3.0, v_ref_m_s=0.2),
        ),
    )
    f = MovementField(m)
    assert f.refs_s(0.5, 0.5) == (2.0, 0.5)  # inside the triangle: its z, default v
    assert f.refs_s(3.0, 0.5) == (1.0, 0.1)  # east half-plane only
    assert f.refs_s(-4.5, -4.5) == (3.0, 0.2)
    assert f.refs_s(1.5, -1.0) == (1.0, 0.5)  # nowhere: defaults
    z, v = f.refs(np.array([0.5, 3.0]), np.array([0.5, 0.5]))
    assert z.tolist() == [2.0, 1.0] and v.tolist() == [0.5, 0.1]


def test_tilt_limit_is_counted_with_its_times() -> None:
    s = build_scenario(
        {
            "controller": {"tilt_max_deg": 5.0},
            "movement": {"v_ref_m_s": 1.5},
            "simulation": {"duration_s": 4.0},
        }
    )
    r = simulate(s)
    tilt = r.limits["tilt"]
    assert tilt["steps"] > 0 and tilt["episodes"] >= 1
    assert 0.0 <= tilt["first_t_s"] <= tilt["last_t_s"] <= 4.0
    # the cap holds: the reference tilt never exceeds 5 deg (plus float slack)
    ref = r.log["euler_ref_rad"]
    tilt_ref = np.degrees(np.arccos(np.cos(ref[:, 0]) * np.cos(ref[:, 1])))
    assert tilt_ref.max() <= 5.0 + 1e-6


def test_tangent_yaw_points_along_the_direction_of_travel() -> None:
    s = build_scenario({"movement": {"yaw_mode": "tangent"}, "simulation": {"duration_s": 15.0}})
    r = simulate(s)
    late = r.log["t_s"] > 10.0
    yaw = frames.euler_from_quat(r.log["q_ned_frd"][late])[:, 2]
    vel = r.log["vel_ned_m_s"][late]
    course = np.arctan2(vel[:, 1], vel[:, 0])
    assert np.degrees(np.abs(frames.wrap_pi(yaw - course))).max() < 5.0


def test_se3_baseline_flies_the_same_path() -> None:
    from quadtune.sim.metrics import compute_metrics

    s = build_scenario({"controller": {"type": "se3"}, "simulation": {"duration_s": 15.0}})
    m = compute_metrics(simulate(s), "se3")
    assert m["rms_xy_m"] < 0.01 and m["rms_z_m"] < 0.01


def test_thesis_and_enu_frames_both_ways_on_a_real_flight(ulog_samples) -> None:
    """Real PX4 NED data through every frame converter and back, and the physics agrees."""
    from pyulog import ULog

    u = ULog(
        str(ulog_samples / "px4v1.15dev_sitl_quad_takeoff_loiter_rtl.ulg"),
        ["vehicle_local_position", "vehicle_attitude"],
    )
    lp = u.get_dataset("vehicle_local_position").data
    pos_ned = np.column_stack([lp["x"], lp["y"], lp["z"]]).astype(float)
    vel_ned = np.column_stack([lp["vx"], lp["vy"], lp["vz"]]).astype(float)
    for there, back in (
        (frames.nwu_from_ned, frames.ned_from_nwu),
        (frames.enu_from_ned, frames.ned_from_enu),
    ):
        np.testing.assert_array_equal(back(there(pos_ned)), pos_ned)
    # both z-up frames see the climb to about 2.2 m as a positive height and upward speed
    climbing = vel_ned[:, 2] < -0.5
    assert climbing.any()
    assert (frames.enu_from_ned(vel_ned)[climbing, 2] > 0).all()
    assert (frames.nwu_from_ned(vel_ned)[climbing, 2] > 0).all()
    assert frames.enu_from_ned(pos_ned)[:, 2].max() > 2.0
    # the thesis's thrust direction from the converted angles is PX4's -R e3 of the same attitude
    att = u.get_dataset("vehicle_attitude").data
    q = np.column_stack([att[f"q[{i}]"] for i in range(4)]).astype(float)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    e_ned = frames.euler_from_quat(q)
    r, p, y = frames.euler_nwu_from_ned(e_ned).T
    thesis = np.column_stack(
        [
            np.sin(y) * np.sin(r) + np.cos(y) * np.cos(r) * np.sin(p),
            -np.cos(y) * np.sin(r) + np.sin(y) * np.cos(r) * np.sin(p),
            np.cos(r) * np.cos(p),
        ]
    )
    np.testing.assert_allclose(
        frames.ned_from_nwu(thesis), -frames.dcm_from_quat(q)[:, :, 2], atol=1e-9
    )
    np.testing.assert_allclose(frames.euler_ned_from_nwu(frames.euler_nwu_from_ned(e_ned)), e_ned)


@pytest.mark.parametrize("fraction", [0.1, 0.4])
def test_se3_vertical_floor_is_the_configured_fraction_of_the_weight(fraction: float) -> None:
    from quadtune.core.controller import Se3Controller
    from quadtune.core.params import G_M_S2

    s = build_scenario({"controller": {"type": "se3", "min_vertical_thrust_fraction": fraction}})
    curve = build_curve(s.trajectory)
    ctrl = Se3Controller(s, curve, 0.004)
    # level, at rest, 20 m above the reference height: the law asks for less than the floor,
    # so the commanded force is held at the floor; level, the thrust is exactly that force
    x, y = curve.points_m[0]
    ctrl.linear_update((float(x), float(y), -(s.movement.z_ref_m + 20.0)), (0.0, 0.0, 0.0), 0.0)
    ctrl.angular_update((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    thrust = ctrl.get_controls()[3]
    assert thrust == pytest.approx(fraction * s.vehicle.mass_kg * G_M_S2, rel=1e-12)
    assert ctrl.limits["vertical"].as_dict()["steps"] == 1
