"""Analytic reference-angle derivatives against finite differences of the law along flights.

The law's reference angles are differentiated numerically along the local motion through states
taken from simulated flights (the 0.4 m thesis circle at 1.5 m/s, in the transient and on the
path): five-point central differences with h = 1 ms of the angles the position controller
computes. Their truncation error is ~h^4 |eta^(5)| / 30 (~1e-9 rad/s here) and the rounding
error ~1e-16 |eta| / h^2 (~1e-10 rad/s^2), so a relative tolerance of 1e-6 of the derivative's
scale (plus 1e-6 absolute) leaves two orders of margin and still catches any wrong term (a
dropped term of the jets changes the result by percent).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from quadtune.config import load_config
from quadtune.core import refderiv
from quadtune.core.params import G_M_S2
from quadtune.core.position import PositionController
from quadtune.core.trajectory import build_curve
from quadtune.sim.simulate import simulate

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "thesis_circle.yaml"
H_S = 1e-3
RTOL, ATOL = 1e-6, 1e-6
State = list[float]


def _controller(overrides: tuple[str, ...]) -> tuple[PositionController, float]:
    s = load_config(CONFIG, overrides)
    curve = build_curve(s.trajectory, s.initial.pos_ned_m[:2])
    return PositionController(
        curve, s.movement, s.gains, s.vehicle, s.controller
    ), s.vehicle.mass_kg


def _rk4(f: Callable[[State], State], x: State, h: float) -> State:
    k1 = f(x)
    k2 = f([a + h / 2 * b for a, b in zip(x, k1, strict=True)])
    k3 = f([a + h / 2 * b for a, b in zip(x, k2, strict=True)])
    k4 = f([a + h * b for a, b in zip(x, k3, strict=True)])
    return [
        a + h / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)
    ]


def _fd_derivatives(
    pc: PositionController, flow: Callable[[State], State], x0: State
) -> tuple[np.ndarray, np.ndarray, bool]:
    """First and second derivatives of (roll, pitch, yaw) references along the flow from x0,
    by five-point differences; and whether the limit state stayed the same over the stencil."""
    xs = {0: x0}
    fwd = back = x0
    for i in (1, 2):
        fwd, back = _rk4(flow, fwd, H_S), _rk4(flow, back, -H_S)
        xs[i], xs[-i] = fwd, back
    ang, limited = {}, set()
    for i, x in xs.items():
        pc.update((x[0], x[1], x[2]), (x[3], x[4], x[5]))
        o = pc.output()
        ang[i] = np.array([o.roll_ref_rad, o.pitch_ref_rad, o.yaw_ref_rad])
        limited.add(o.limited)
    un = np.unwrap(np.array([ang[i] for i in (-2, -1, 0, 1, 2)]), axis=0)  # yaw near +-pi
    ang = {i: un[i + 2] for i in (-2, -1, 0, 1, 2)}
    d1 = (-ang[2] + 8 * ang[1] - 8 * ang[-1] + ang[-2]) / (12 * H_S)
    d2 = (-ang[2] + 16 * ang[1] - 30 * ang[0] + 16 * ang[-1] - ang[-2]) / (12 * H_S * H_S)
    return d1, d2, len(limited) == 1


def _check(analytic: tuple[float, ...], d1: np.ndarray, d2: np.ndarray) -> None:
    a = np.array(analytic)
    scale1 = max(float(np.max(np.abs(d1))), 1.0)
    scale2 = max(float(np.max(np.abs(d2))), 1.0)
    np.testing.assert_allclose(a[:3], d1, rtol=0, atol=ATOL + RTOL * scale1)
    np.testing.assert_allclose(a[3:], d2, rtol=0, atol=ATOL + RTOL * scale2)


CASES = {
    "fixed yaw": ("movement.yaw_deg=20",),
    "yaw along the tangent": ("movement.yaw_mode=tangent",),
    "tilt cap active": ("controller.tilt_max_deg=15",),
    "speed adapted to curvature": ("movement.adaptive_speed=true",),
}


def _applied_accel(pc: PositionController, mass_kg: float) -> tuple[float, float, float]:
    """The acceleration (NED) the limited thrust and reference attitude give:
    g e3 - (u/m) R e3, R e3 = (c_psi s_theta c_phi + s_psi s_phi, ..., c_theta c_phi)."""
    o = pc.output()
    r, p, y = o.roll_ref_rad, o.pitch_ref_rad, o.yaw_ref_rad
    b3 = (
        math.cos(y) * math.sin(p) * math.cos(r) + math.sin(y) * math.sin(r),
        math.sin(y) * math.sin(p) * math.cos(r) - math.cos(y) * math.sin(r),
        math.cos(p) * math.cos(r),
    )
    k = o.thrust_n / mass_kg
    return (-k * b3[0], -k * b3[1], G_M_S2 - k * b3[2])


@pytest.mark.parametrize("case", list(CASES))
def test_commanded_motion_matches_the_law_flown_exactly(case: str) -> None:
    """States from the ideal-inner-loop flight; the motion flies the law's limited thrust and
    reference attitude exactly."""
    over = ("movement.v_ref_m_s=1.5", "simulation.model=ideal", "simulation.duration_s=4")
    over += CASES[case]
    flight = simulate(load_config(CONFIG, over))
    pc, mass = _controller(over)

    def flow(x: State) -> State:
        pc.update((x[0], x[1], x[2]), (x[3], x[4], x[5]))
        return [x[3], x[4], x[5], *_applied_accel(pc, mass)]

    checked, limited = 0, 0
    for i in range(0, len(flight.log["t_s"]), 10):
        x0 = [*flight.log["pos_ned_m"][i], *flight.log["vel_ned_m_s"][i]]
        d1, d2, same = _fd_derivatives(pc, flow, x0)
        if not same:
            continue  # a limit switches inside the stencil: the law has a kink there
        pc.update((x0[0], x0[1], x0[2]), (x0[3], x0[4], x0[5]))
        limited += pc.output().limited
        _check(pc.reference_derivatives(), d1, d2)
        checked += 1
    assert checked >= 15
    assert (limited >= 5) == (case == "tilt cap active")


def _quat_step(q: State, w: tuple[float, float, float]) -> State:
    """q' = q (x) (0, w) / 2."""
    a, b, c, d = q
    p, r, s = w[0] / 2, w[1] / 2, w[2] / 2
    return [
        -b * p - c * r - d * s,
        a * p + c * s - d * r,
        a * r - b * s + d * p,
        a * s + b * r - c * p,
    ]


def test_thrust_motion_matches_the_law_along_a_rigid_body_flight() -> None:
    """States (pose, velocity, attitude, body rates) from the rigid-body flight with sensor noise;
    the motion is the rigid body's: thrust u(p, v) of the law along -z_body, rates held."""
    over = ("movement.v_ref_m_s=1.5", "controller.ref_derivatives=analytic")
    over += ("simulation.duration_s=6",)
    flight = simulate(load_config(CONFIG, over))
    pc, mass = _controller(over)
    log = flight.log
    checked = 0
    for i in range(5, len(log["t_s"]), 12):
        omega = tuple(float(v) for v in log["omega_frd_rad_s"][i])

        def flow(x: State, omega: tuple[float, ...] = omega) -> State:
            pc.update((x[0], x[1], x[2]), (x[3], x[4], x[5]))
            q = x[6:10]
            n = math.sqrt(sum(v * v for v in q))
            acc, _ = refderiv.thrust_motion(
                (q[0] / n, q[1] / n, q[2] / n, q[3] / n),
                (omega[0], omega[1], omega[2]),
                pc.output().thrust_n,
                0.0,
                mass,
            )
            return [x[3], x[4], x[5], *acc, *_quat_step(q, (omega[0], omega[1], omega[2]))]

        x0 = [*log["pos_ned_m"][i], *log["vel_ned_m_s"][i], *log["q_ned_frd"][i]]
        d1, d2, same = _fd_derivatives(pc, flow, x0)
        if not same:
            continue
        pc.update((x0[0], x0[1], x0[2]), (x0[3], x0[4], x0[5]))
        q0 = (x0[6], x0[7], x0[8], x0[9])
        _check(pc.reference_derivatives(q0, (omega[0], omega[1], omega[2])), d1, d2)
        checked += 1
    assert checked >= 15


def test_curve_fourth_derivatives_against_differences() -> None:
    """Exact 4th-order partials of a non-polynomial curve (the superellipse, with abs and
    fractional powers) against central differences of the exact 2nd-order ones."""
    s = load_config(CONFIG, ("trajectory.shape=superellipse",))
    curve = build_curve(s.trajectory)
    x, y, h = -0.4, 0.9, 1e-3
    d = curve.derivatives4_s(x, y)
    assert d[:6] == curve.eval_s(x, y)

    def second(xx: float, yy: float) -> np.ndarray:
        return np.array(curve.eval_s(xx, yy)[3:])

    k = h / 10  # central differences: error ~k^2/6 |f^(5)|, rounding ~1e-16/k
    dx = (second(x + k, y) - second(x - k, y)) / (2 * k)
    dy = (second(x, y + k) - second(x, y - k)) / (2 * k)
    # fxxx, fxxy, fxyy, fyyy from d/dx (fxx, fxy, fyy) and d/dy fyy
    np.testing.assert_allclose(d[6:10], [dx[0], dx[1], dx[2], dy[2]], rtol=1e-5, atol=1e-5)
    dxx = (second(x + h, y) - 2 * second(x, y) + second(x - h, y)) / h**2
    dyy = (second(x, y + h) - 2 * second(x, y) + second(x, y - h)) / h**2
    # fxxxx = d2/dx2 fxx, fxxyy = d2/dx2 fyy, fyyyy = d2/dy2 fyy
    np.testing.assert_allclose(
        [d[10], d[12], d[14]], [dxx[0], dxx[2], dyy[2]], rtol=1e-4, atol=1e-3
    )
