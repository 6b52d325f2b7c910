"""The off-board math in core/offboard.py: thrust mapping, prediction, fence, integral action."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from quadtune.core.offboard import (
    Fence,
    OffboardLaw,
    normalised_thrust,
    predict_state,
    turn_rate_rad_s,
)
from quadtune.core.params import G_M_S2, Offboard, Scenario
from quadtune.core.trajectory import build_curve


def _scenario(**off: float) -> Scenario:
    return replace(Scenario(), offboard=replace(Offboard(), **off))


def test_normalised_thrust_is_linear_through_hover_and_clipped() -> None:
    assert normalised_thrust(9.80665, 9.80665, 0.49) == pytest.approx(0.49)
    assert normalised_thrust(2 * 9.80665, 9.80665, 0.49) == pytest.approx(0.98)
    assert normalised_thrust(100.0, 9.80665, 0.49) == 1.0
    assert normalised_thrust(-1.0, 9.80665, 0.49) == 0.0


def test_turn_rate_on_a_circle_is_speed_over_radius_with_direction_sign() -> None:
    s = Scenario()
    curve = build_curve(s.trajectory)
    cx, cy = s.trajectory.center_m
    r = 0.5  # off the 0.4 m path: the level curve through the vehicle has radius 0.5 m
    x, y = cx + r, cy
    for direction in ("ccw", "cw"):
        sigma = curve.sigma(direction)
        # velocity along the direction of travel at 0.3 m/s: tangent = sigma * J n, n = +x
        vx, vy = 0.0, sigma * 0.3
        assert turn_rate_rad_s(curve, sigma, x, y, vx, vy) == pytest.approx(
            sigma * 0.3 / r, rel=1e-9
        )


def test_prediction_moves_along_the_circle_it_turns_on() -> None:
    """A point on a circle of radius R at speed v, predicted by tau at omega = v/R, stays on it
    and advances by the angle omega*tau (exact kinematics, so to rounding)."""
    R, v, tau = 0.4, 1.5, 0.25
    omega = v / R
    pos, vel = (R, 0.0, -1.0), (0.0, v, 0.3)
    (px, py, pd), (vx, vy, vd) = predict_state(pos, vel, omega, tau)
    assert math.hypot(px, py) == pytest.approx(R, abs=1e-12)
    assert math.atan2(py, px) == pytest.approx(omega * tau, abs=1e-12)
    assert math.hypot(vx, vy) == pytest.approx(v, abs=1e-12)
    assert (pd, vd) == (-1.0, 0.3)  # vertical left as measured
    # straight line limit and lag 0
    (qx, qy, _), _ = predict_state((0.0, 0.0, 0.0), (1.0, 2.0, 0.0), 0.0, 0.5)
    assert (qx, qy) == pytest.approx((0.5, 1.0), abs=1e-12)
    assert predict_state(pos, vel, omega, 0.0) == (pos, vel)


def test_fence_is_bounds_widened_plus_height_band() -> None:
    s = replace(
        Scenario(),
        trajectory=replace(Scenario().trajectory, bounds_m=(-2.0, 1.0, -1.0, 2.0)),
        offboard=replace(Offboard(), fence_margin_m=0.5, fence_height_m=(0.2, 3.0)),
    )
    f = Fence.from_scenario(s)
    assert f.breach((-2.4, 2.4, -1.0)) is None
    assert "x = -2.60" in (f.breach((-2.6, 0.0, -1.0)) or "")
    assert "y = 2.60" in (f.breach((0.0, 2.6, -1.0)) or "")
    assert "height = 0.10" in (f.breach((0.0, 0.0, -0.1)) or "")
    assert "height" in (f.breach((0.0, 0.0, -3.5)) or "")


def _hover_law(**off: float) -> OffboardLaw:
    s = _scenario(**off)
    return OffboardLaw(s, build_curve(s.trajectory), hover_thrust=0.5)


def test_height_integral_absorbs_a_hover_thrust_offset_and_estimates_it() -> None:
    """A constant height error Z integrates into an upward command; after the integral
    settles the implied hover thrust moves by exactly that fraction of g."""
    law = _hover_law(ki_z=0.5, lag_s=0.0, ki_f=0.0, ki_v=0.0)
    law.engage(0.0)
    pos = (-0.65, 0.2, -0.80)  # 5 cm below z_ref = 0.85 m, on the circle
    for k in range(101):
        cmd = law.step(k * 0.01, pos, (0.0, 0.0, 0.0))
    # int Z dt = -0.05 m * 1.0 s; each command uses the integral up to the step before it
    assert law.int_z == pytest.approx(-0.05, rel=1e-9)
    assert cmd.accel_int_ned_m_s2[2] == pytest.approx(-0.5 * 0.05 * 0.99, rel=1e-9)
    assert law.hover_thrust_estimate() == pytest.approx(0.5 * (1 + 0.025 / G_M_S2), rel=1e-9)


def test_integrals_freeze_while_a_limit_is_active_and_are_bounded() -> None:
    law = _hover_law(ki_v=1.0, integral_limit_m_s2=0.5)
    law.engage(0.0)
    far = (-0.65 + 3.0, 0.6, -0.85)  # 2.6 m outside the circle: the tilt cap is hit
    cmd = law.step(0.0, far, (0.0, 0.0, 0.0))
    for k in range(1, 50):
        cmd = law.step(k * 0.01, far, (0.0, 0.0, 0.0))
    assert cmd.law.limited
    assert law.int_f == 0.0 and law.int_v == 0.0
    assert law.limit_held(0.49) is None  # active 0.48 s < limit_stop_s = 1 s
    for k in range(50, 120):
        law.step(k * 0.01, far, (0.0, 0.0, 0.0))
    name, held = law.limit_held(1.19) or ("", 0.0)
    assert name == "tilt" and held >= 1.0
    law.reset()  # engagement: the episode and the counters start again
    assert law.limit_held(1.19) is None and law.position.limits["tilt"].steps == 0
    law2 = _hover_law(ki_v=10.0, integral_limit_m_s2=0.5, lag_s=0.0)
    law2.engage(0.0)
    law2.int_v = -100.0
    extra = law2.step(0.0, (-0.25, 0.6, -0.85), (0.0, 0.0, 0.0)).accel_int_ned_m_s2
    assert math.hypot(extra[0], extra[1]) == pytest.approx(0.5, rel=1e-9)


def test_engage_holds_the_heading_and_drag_feed_forward_cancels_drag() -> None:
    law = _hover_law(drag_coeff_n_s_m=1.0, ki_f=0.0, ki_z=0.0, ki_v=0.0, lag_s=0.0)
    law.engage(math.radians(30.0))
    cmd = law.step(0.0, (-0.65, 0.2, -0.85), (0.3, 0.0, 0.1))
    assert cmd.law.yaw_ref_rad == pytest.approx(math.radians(30.0))
    assert cmd.accel_int_ned_m_s2 == pytest.approx((0.3, 0.0, 0.1))  # c/m * v, m = 1 kg


# --- the take-off settle rule: judged against the estimate's own noise ----------------------


def _window(
    n: int, pos: tuple[float, float, float], wobble_m: float = 0.0, vel_z: float = 0.0
) -> list[tuple[float, tuple[float, float, float], tuple[float, float, float]]]:
    """``n`` samples over 1 s at ``pos``, x alternating by +-``wobble_m``, climbing at vel_z."""
    out = []
    for i in range(n):
        t = i / (n - 1)
        x = pos[0] + (wobble_m if i % 2 else -wobble_m)
        out.append((t, (x, pos[1], pos[2] + vel_z * t), (0.0, 0.0, vel_z)))
    return out


def test_settle_band_is_the_reported_accuracy_else_twice_the_wander_never_below_5_cm() -> None:
    from quadtune.core.offboard import SETTLE_BAND_FLOOR_M, settle_band_m

    assert settle_band_m(0.3, 0.01) == pytest.approx(0.3)  # EKF2 on GPS reports ~0.3 m
    assert settle_band_m(math.nan, 0.1) == pytest.approx(0.2)  # nothing reported: the wander
    assert settle_band_m(0.0, 0.1) == pytest.approx(0.2)  # 0 means "not reported" too
    assert settle_band_m(0.001, 0.0) == SETTLE_BAND_FLOOR_M  # mocap: the 5 cm floor


def test_a_wandering_estimate_settles_within_its_accuracy_where_5_cm_would_not() -> None:
    from quadtune.core.offboard import settle_check

    target = (0.0, 0.0, -0.85)
    # mean 0.15 m off in x, 0.3 m wander: inside the reported 0.3 m, outside a fixed 5 cm
    w = _window(50, (0.15, 0.0, -0.85), wobble_m=0.3)
    assert settle_check(w, target, 0.3, 0.15).settled
    assert not settle_check(w, target, 0.01, 0.01).settled  # a precise estimator: not yet
    # the mean, not one sample, decides: the same wander centred on the target settles at 5 cm
    centred = _window(50, target, wobble_m=0.3)
    assert settle_check(centred, target, 0.01, 0.01).err_h_m < 1e-9


def test_a_steady_climb_is_not_settled_even_when_it_passes_the_target() -> None:
    from quadtune.core.offboard import SETTLE_SPEED_M_S, settle_check

    climbing = _window(50, (0.0, 0.0, -0.85 + 0.1), vel_z=-0.2)  # crossing -0.85 at 0.2 m/s
    check = settle_check(climbing, (0.0, 0.0, -0.85), 0.3, 0.3)
    assert check.err_v_m < check.band_v_m and check.speed_m_s > SETTLE_SPEED_M_S
    assert not check.settled
    assert "mean velocity" in check.describe()


def test_an_empty_window_is_not_settled() -> None:
    from quadtune.core.offboard import settle_check

    assert not settle_check([], (0.0, 0.0, -1.0), 0.3, 0.3).settled


def test_lead_sends_the_tilt_plus_lead_times_its_filtered_rate() -> None:
    s = _scenario(lead_s=0.2, lead_filter_s=0.005)
    law = OffboardLaw(s, build_curve(s.trajectory), 0.5, 0.0)
    assert law._lead(0.0, 0.0, 0.01) == (0.0, 0.0)  # the first sample has no rate
    roll, pitch = law._lead(0.01, -0.02, 0.01)  # 1 rad/s and -2 rad/s, filter k = 2/3
    assert roll == pytest.approx(0.01 + 0.2 * (2 / 3) * 1.0)
    assert pitch == pytest.approx(-0.02 + 0.2 * (2 / 3) * -2.0)
    off = OffboardLaw(_scenario(), build_curve(s.trajectory), 0.5, 0.0)
    off._lead(0.0, 0.0, 0.01)
    assert off._lead(0.01, -0.02, 0.01) == (0.01, -0.02)  # lead_s 0: unchanged
