"""Analytic first and second time derivatives of the reference angles (`analytic` option).

The position law is a known function of the state, ``a_cmd = A(p, v)``, and the reference angles
are a known function of ``a_cmd`` (docs/control-law.md section 3). Along the motion
``p' = v``, ``v' = a``, ``v'' = a'``, every quantity of the law is carried as a second-order
*jet* ``(q, q', q'')``: a value with its first and second time derivatives. Order k of a jet
needs the motion only to order k, so a motion given as (p, v, a, a') gives exact jets in one
pass. Two motions:

- :func:`commanded_motion`: the vehicle flies the law exactly, ``a = a_cmd`` and
  ``a' = d a_cmd/dt`` (two passes: ``(p, v, 0)`` gives ``a_cmd``, ``(p, v, a_cmd)`` its rate).
  The acceleration is the one the limits leave (vertical floor, tilt cap, thrust cap).
- :func:`thrust_motion`: the acceleration the vehicle actually has, from its attitude, body rates
  and thrust, ``a = g e3 - (u/m) R e3``. The attitude loop uses this one: the derivative is then
  the rate at which the reference really moves, also while the attitude still lags it (with the
  commanded motion, a lagging attitude meets a reference rate that never comes, and the loop
  settles on a standing error of about ``(k + alpha)/(k alpha)`` times that rate).
 The jets then go through the thrust-to-angle
extraction (``t = m (a - g e3)``, ``w = -t/|t|``, ``roll = asin(s_psi w_n - c_psi w_e)``,
``pitch = atan2(c_psi w_n + s_psi w_e, w_d)``). The jet of ``f`` and its first and second
derivatives at ``p(t)`` needs the partial derivatives of ``f`` up to fourth order
(:meth:`quadtune.core.trajectory.Curve.derivatives4_s`, exact, from :mod:`quadtune.core.expr`).

Every function here takes and returns floats, tuples of floats and the named parameter sets of
:mod:`quadtune.core.lawparams` (read by field name only, so the compiled loop's records with
the same fields do as well), and calls only ``math`` and functions of this module, so the
module compiles with numba as it is (jit each function, callees
first: :data:`SCALAR_FUNCTIONS` lists them in that order). Units: SI (m, s, rad, N), NED, height up.
"""

from __future__ import annotations

import math

from quadtune.core.lawparams import LawGains, LawRefs, VehicleLimits, YawMode

Jet = tuple[float, float, float]
#: f and its partial derivatives up to 4th order, in this order:
#: f, fx, fy, fxx, fxy, fyy, fxxx, fxxy, fxyy, fyyy, fxxxx, fxxxy, fxxyy, fxyyy, fyyyy
Derivs4 = tuple[
    float, float, float, float, float, float, float, float,
    float, float, float, float, float, float, float,
]  # fmt: skip
G_M_S2 = 9.80665  # as core.params (kept literal: a compiled copy needs no other module)


# --- jet arithmetic: (value, first derivative, second derivative) ---------------------------------


def j_add(a: Jet, b: Jet) -> Jet:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def j_sub(a: Jet, b: Jet) -> Jet:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def j_scale(c: float, a: Jet) -> Jet:
    return (c * a[0], c * a[1], c * a[2])


def j_mul(a: Jet, b: Jet) -> Jet:
    return (a[0] * b[0], a[1] * b[0] + a[0] * b[1], a[2] * b[0] + 2.0 * a[1] * b[1] + a[0] * b[2])


def j_div(a: Jet, b: Jet) -> Jet:
    q0 = a[0] / b[0]
    q1 = (a[1] - q0 * b[1]) / b[0]
    return (q0, q1, (a[2] - 2.0 * q1 * b[1] - q0 * b[2]) / b[0])


def j_sqrt(a: Jet) -> Jet:
    s0 = math.sqrt(a[0])
    s1 = a[1] / (2.0 * s0)
    return (s0, s1, (a[2] - 2.0 * s1 * s1) / (2.0 * s0))


def j_asin(a: Jet) -> Jet:
    x = max(-1.0, min(1.0, a[0]))
    c = math.sqrt(max(1.0 - x * x, 1e-300))
    y1 = a[1] / c
    return (math.asin(x), y1, (a[2] + x * y1 * y1) / c)


def j_atan2(y: Jet, x: Jet) -> Jet:
    r2 = x[0] * x[0] + y[0] * y[0]
    num = x[0] * y[1] - y[0] * x[1]
    t1 = num / r2
    num1 = x[0] * y[2] - y[0] * x[2]
    r21 = 2.0 * (x[0] * x[1] + y[0] * y[1])
    return (math.atan2(y[0], x[0]), t1, (num1 - t1 * r21) / r2)


def j_field(
    g: float, gx: float, gy: float, gxx: float, gxy: float, gyy: float, px: Jet, py: Jet
) -> Jet:
    """Jet of g(x(t), y(t)) from g's gradient and Hessian at the point and the position jets."""
    dx, dy = px[1], py[1]
    return (
        g,
        gx * dx + gy * dy,
        gxx * dx * dx + 2.0 * gxy * dx * dy + gyy * dy * dy + gx * px[2] + gy * py[2],
    )


# --- the law in jets ----------------------------------------------------------------------------


def curve_jets(d: Derivs4, px: Jet, py: Jet) -> tuple[Jet, Jet, Jet, Jet, Jet, Jet]:
    """Jets of f, fx, fy, fxx, fxy, fyy along the position jets."""
    return (
        j_field(d[0], d[1], d[2], d[3], d[4], d[5], px, py),
        j_field(d[1], d[3], d[4], d[6], d[7], d[8], px, py),
        j_field(d[2], d[4], d[5], d[7], d[8], d[9], px, py),
        j_field(d[3], d[6], d[7], d[10], d[11], d[12], px, py),
        j_field(d[4], d[7], d[8], d[11], d[12], d[13], px, py),
        j_field(d[5], d[8], d[9], d[12], d[13], d[14], px, py),
    )


def horizontal_accel_jets(
    d: Derivs4,
    px: Jet,
    py: Jet,
    vx: Jet,
    vy: Jet,
    refs: LawRefs,
    gains: LawGains,
) -> tuple[Jet, Jet, Jet, Jet]:
    """Jets of the commanded (north, east) acceleration (m/s^2), equations (1) and (2) of
    docs/control-law.md section 3, and of the unit tangent (tx, ty) (for yaw along the path).

    refs: (z_ref_m, v_ref_m_s, sigma, a_lat_max_m_s2); a_lat_max > 0 adapts the speed to the
    curvature of the level curve, ``min(v_ref, sqrt(a_lat_max / kappa))``, as the law does;
    gains: the law's (k_f, alpha_f and alpha_v are used here)."""
    v_ref, sigma, a_lat_max = refs.v_ref_m_s, refs.sigma, refs.a_lat_max_m_s2
    k_f, alpha_f, alpha_v = gains.k_f, gains.alpha_f, gains.alpha_v
    f, fx, fy, fxx, fxy, fyy = curve_jets(d, px, py)
    gn = j_sqrt(j_add(j_mul(fx, fx), j_mul(fy, fy)))
    nx, ny = j_div(fx, gn), j_div(fy, gn)
    tx, ty = j_scale(-sigma, ny), j_scale(sigma, nx)
    f_dot = j_add(j_mul(fx, vx), j_mul(fy, vy))
    hvx = j_add(j_mul(fxx, vx), j_mul(fxy, vy))
    hvy = j_add(j_mul(fxy, vx), j_mul(fyy, vy))
    vhv = j_add(j_mul(vx, hvx), j_mul(vy, hvy))
    grad_a = j_sub(j_scale(-(alpha_f + k_f), f_dot), j_add(j_scale(alpha_f * k_f, f), vhv))
    nh = j_add(j_mul(nx, hvx), j_mul(ny, hvy))
    dnx = j_div(j_sub(hvx, j_mul(nx, nh)), gn)
    dny = j_div(j_sub(hvy, j_mul(ny, nh)), gn)
    dtx, dty = j_scale(-sigma, dny), j_scale(sigma, dnx)
    speed_t = j_add(j_mul(tx, vx), j_mul(ty, vy))
    target = (v_ref, 0.0, 0.0)
    if a_lat_max > 0.0:
        bend = j_add(j_sub(j_mul(j_mul(fy, fy), fxx), j_scale(2.0, j_mul(j_mul(fx, fy), fxy))),
                     j_mul(j_mul(fx, fx), fyy))  # fmt: skip
        if bend[0] < 0.0:
            bend = j_scale(-1.0, bend)
        kappa = j_div(bend, j_mul(gn, j_mul(gn, gn)))
        if kappa[0] > 0.0 and a_lat_max / kappa[0] < v_ref * v_ref:
            target = j_sqrt(j_div((a_lat_max, 0.0, 0.0), kappa))
    speed_err = j_sub(speed_t, target)
    tan_a = j_sub(j_scale(-alpha_v, speed_err), j_add(j_mul(vx, dtx), j_mul(vy, dty)))
    across = j_div(grad_a, gn)
    ax = j_add(j_mul(nx, across), j_mul(tx, tan_a))
    ay = j_add(j_mul(ny, across), j_mul(ty, tan_a))
    return ax, ay, tx, ty


def thrust_jets(
    ax: Jet,
    ay: Jet,
    ad: Jet,
    mass_kg: float,
    tan_tilt_max: float,
    min_vertical_n: float,
    max_thrust_n: float,
) -> tuple[Jet, Jet, Jet, Jet]:
    """Jets of the limited thrust vector t (N, NED) and of |t| before the thrust cap, with the
    limits of the position controller: vertical floor, tilt cap, thrust cap (magnitude only)."""
    t_n, t_e = j_scale(mass_kg, ax), j_scale(mass_kg, ay)
    t_d = j_scale(mass_kg, (ad[0] - G_M_S2, ad[1], ad[2]))
    if -t_d[0] < min_vertical_n:
        t_d = (-min_vertical_n, 0.0, 0.0)
    h2 = t_n[0] * t_n[0] + t_e[0] * t_e[0]
    h_max = -t_d[0] * tan_tilt_max
    if h2 > h_max * h_max:
        h = j_sqrt(j_add(j_mul(t_n, t_n), j_mul(t_e, t_e)))
        ratio = j_div(j_scale(-tan_tilt_max, t_d), h)
        t_n, t_e = j_mul(t_n, ratio), j_mul(t_e, ratio)
    u = j_sqrt(j_add(j_add(j_mul(t_n, t_n), j_mul(t_e, t_e)), j_mul(t_d, t_d)))
    if u[0] > max_thrust_n:
        cap = j_div((max_thrust_n, 0.0, 0.0), u)
        return j_mul(t_n, cap), j_mul(t_e, cap), j_mul(t_d, cap), u
    return t_n, t_e, t_d, u


def angle_jets(t_n: Jet, t_e: Jet, t_d: Jet, u: Jet, s_yaw: Jet, c_yaw: Jet) -> tuple[Jet, Jet]:
    """Roll and pitch jets (rad) from the thrust vector jets and the yaw's sine and cosine."""
    wn, we = j_div(j_scale(-1.0, t_n), u), j_div(j_scale(-1.0, t_e), u)
    wd = j_div(j_scale(-1.0, t_d), u)
    roll = j_asin(j_sub(j_mul(s_yaw, wn), j_mul(c_yaw, we)))
    pitch = j_atan2(j_add(j_mul(c_yaw, wn), j_mul(s_yaw, we)), wd)
    return roll, pitch


def law_jets(
    d: Derivs4,
    px: Jet,
    py: Jet,
    height: Jet,
    vx: Jet,
    vy: Jet,
    h_dot: Jet,
    refs: LawRefs,
    gains: LawGains,
    vehicle: VehicleLimits,
) -> tuple[Jet, Jet, Jet, Jet, Jet, Jet]:
    """One pass of the law in jets.

    refs as :func:`horizontal_accel_jets`; gains: the law's; vehicle: its mass and limits.
    Returns the jets of the applied acceleration (north, east, down; m/s^2) and of
    (t_n, t_e, t_d) thrust (N)."""
    k_z, alpha_z = gains.k_z, gains.alpha_z
    mass, tan_tilt = vehicle.mass_kg, vehicle.tan_tilt_max
    min_vert, max_thrust = vehicle.min_vertical_n, vehicle.max_thrust_n
    ax, ay, _, _ = horizontal_accel_jets(d, px, py, vx, vy, refs, gains)
    z_err = (height[0] - refs.z_ref_m, height[1], height[2])
    a_up = j_sub(j_scale(-(alpha_z + k_z), h_dot), j_scale(alpha_z * k_z, z_err))
    t_n, t_e, t_d, _ = thrust_jets(
        ax, ay, j_scale(-1.0, a_up), mass, tan_tilt, min_vert, max_thrust
    )
    acc_n, acc_e = j_scale(1.0 / mass, t_n), j_scale(1.0 / mass, t_e)
    acc_d = j_scale(1.0 / mass, t_d)
    acc_d = (acc_d[0] + G_M_S2, acc_d[1], acc_d[2])
    return acc_n, acc_e, acc_d, t_n, t_e, t_d


def _state_jets(
    pos: tuple[float, float, float],
    vel: tuple[float, float, float],
    acc: tuple[float, float, float],
    jerk: tuple[float, float, float],
) -> tuple[Jet, Jet, Jet, Jet, Jet, Jet]:
    """Jets of north, east, height (up) and their rates from the motion (NED)."""
    return (
        (pos[0], vel[0], acc[0]),
        (pos[1], vel[1], acc[1]),
        (-pos[2], -vel[2], -acc[2]),
        (vel[0], acc[0], jerk[0]),
        (vel[1], acc[1], jerk[1]),
        (-vel[2], -acc[2], -jerk[2]),
    )


def commanded_motion(
    d: Derivs4,
    pos_ned_m: tuple[float, float, float],
    vel_ned_m_s: tuple[float, float, float],
    refs: LawRefs,
    gains: LawGains,
    vehicle: VehicleLimits,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Acceleration (m/s^2) and jerk (m/s^3), NED, of the motion that flies the law exactly:
    the applied (limited) commanded acceleration and its derivative along itself."""
    zero = (0.0, 0.0, 0.0)
    px, py, h, vx, vy, hd = _state_jets(pos_ned_m, vel_ned_m_s, zero, zero)
    out = law_jets(d, px, py, h, vx, vy, hd, refs, gains, vehicle)
    acc = (out[0][0], out[1][0], out[2][0])
    px, py, h, vx, vy, hd = _state_jets(pos_ned_m, vel_ned_m_s, acc, zero)
    out = law_jets(d, px, py, h, vx, vy, hd, refs, gains, vehicle)
    return acc, (out[0][1], out[1][1], out[2][1])


def thrust_motion(
    q_ned_frd: tuple[float, float, float, float],
    omega_frd_rad_s: tuple[float, float, float],
    thrust_n: float,
    thrust_rate_n_s: float,
    mass_kg: float,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Acceleration and jerk (NED) of a rigid body whose thrust u acts along -z_body:
    ``a = g e3 - (u/m) b3`` and ``a' = -(u'/m) b3 - (u/m) R (q, -p, 0)``, b3 = R e3."""
    w, x, y, z = q_ned_frd
    p, q, _ = omega_frd_rad_s
    # columns of R (body -> NED): c1 = R e1, c2 = R e2, c3 = R e3
    c1 = (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y))
    c2 = (2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x))
    c3 = (2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y))
    k = thrust_n / mass_kg
    kd = thrust_rate_n_s / mass_kg
    acc = (-k * c3[0], -k * c3[1], G_M_S2 - k * c3[2])
    jerk = (
        -kd * c3[0] - k * (q * c1[0] - p * c2[0]),
        -kd * c3[1] - k * (q * c1[1] - p * c2[1]),
        -kd * c3[2] - k * (q * c1[2] - p * c2[2]),
    )
    return acc, jerk


def predict_motion(
    pos_ned_m: tuple[float, float, float],
    vel_ned_m_s: tuple[float, float, float],
    acc_ned_m_s2: tuple[float, float, float],
    dt_s: float,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Position and velocity dt_s ahead at constant acceleration (a measurement's age made up)."""
    h = 0.5 * dt_s * dt_s
    return (
        (
            pos_ned_m[0] + vel_ned_m_s[0] * dt_s + acc_ned_m_s2[0] * h,
            pos_ned_m[1] + vel_ned_m_s[1] * dt_s + acc_ned_m_s2[1] * h,
            pos_ned_m[2] + vel_ned_m_s[2] * dt_s + acc_ned_m_s2[2] * h,
        ),
        (
            vel_ned_m_s[0] + acc_ned_m_s2[0] * dt_s,
            vel_ned_m_s[1] + acc_ned_m_s2[1] * dt_s,
            vel_ned_m_s[2] + acc_ned_m_s2[2] * dt_s,
        ),
    )


def thrust_rate(
    d: Derivs4,
    pos_ned_m: tuple[float, float, float],
    vel_ned_m_s: tuple[float, float, float],
    acc_ned_m_s2: tuple[float, float, float],
    refs: LawRefs,
    gains: LawGains,
    vehicle: VehicleLimits,
) -> float:
    """d/dt of the commanded thrust (N/s, after the thrust cap) along a motion with this
    acceleration (it needs the acceleration only, not the jerk)."""
    zero = (0.0, 0.0, 0.0)
    px, py, h, vx, vy, hd = _state_jets(pos_ned_m, vel_ned_m_s, acc_ned_m_s2, zero)
    out = law_jets(d, px, py, h, vx, vy, hd, refs, gains, vehicle)
    t_n, t_e, t_d = out[3], out[4], out[5]
    u = j_sqrt(j_add(j_add(j_mul(t_n, t_n), j_mul(t_e, t_e)), j_mul(t_d, t_d)))
    return u[1]


def reference_angle_derivatives(
    d: Derivs4,
    pos_ned_m: tuple[float, float, float],
    vel_ned_m_s: tuple[float, float, float],
    acc_ned_m_s2: tuple[float, float, float],
    jerk_ned_m_s3: tuple[float, float, float],
    refs: LawRefs,
    gains: LawGains,
    vehicle: VehicleLimits,
    yaw: YawMode,
) -> tuple[float, float, float, float, float, float]:
    """(roll', pitch', yaw', roll'', pitch'', yaw'') of the references, rad/s and rad/s^2,
    along a motion with this acceleration and jerk (NED).

    d: f and its partials up to 4th order at (north, east) of ``pos_ned_m``; refs, gains and
    vehicle as :func:`law_jets`; yaw: along the tangent or fixed. The motion comes
    from :func:`commanded_motion` (the law flown exactly) or :func:`thrust_motion` (the
    vehicle's attitude, rates and thrust).
    """
    px, py, h, vx, vy, hd = _state_jets(pos_ned_m, vel_ned_m_s, acc_ned_m_s2, jerk_ned_m_s3)
    out = law_jets(d, px, py, h, vx, vy, hd, refs, gains, vehicle)
    t_n, t_e, t_d = out[3], out[4], out[5]
    u = j_sqrt(j_add(j_add(j_mul(t_n, t_n), j_mul(t_e, t_e)), j_mul(t_d, t_d)))
    yaw_fixed = yaw.fixed_rad
    if yaw.tangent:
        _, _, tx, ty = horizontal_accel_jets(d, px, py, vx, vy, refs, gains)
        yaw_j = j_atan2(ty, tx)
        s_yaw, c_yaw = ty, tx
    else:
        yaw_j = (yaw_fixed, 0.0, 0.0)
        s_yaw, c_yaw = (math.sin(yaw_fixed), 0.0, 0.0), (math.cos(yaw_fixed), 0.0, 0.0)
    roll, pitch = angle_jets(t_n, t_e, t_d, u, s_yaw, c_yaw)
    return roll[1], pitch[1], yaw_j[1], roll[2], pitch[2], yaw_j[2]


#: Callees first: jit them in this order into one namespace to compile the module.
SCALAR_FUNCTIONS = (
    j_add,
    j_sub,
    j_scale,
    j_mul,
    j_div,
    j_sqrt,
    j_asin,
    j_atan2,
    j_field,
    curve_jets,
    horizontal_accel_jets,
    thrust_jets,
    angle_jets,
    law_jets,
    _state_jets,
    commanded_motion,
    thrust_motion,
    predict_motion,
    thrust_rate,
    reference_angle_derivatives,
)
