"""Linear drag from the horizontal force balance, and the motor time constant (numpy, scipy).

**Drag.** With the thrust ``T`` along body -z and linear drag ``-k v`` (still air), the
horizontal part of Newton's law in NED is

    m a_h = T_z_norm (m g / h) R[0:2, 2] - k v_h,

where ``T_z_norm`` is PX4's normalised body-z thrust setpoint (negative up), ``h`` the hover
thrust (the normalised thrust that holds ``m g``, measured in the same log) and ``R[0:2, 2]``
the horizontal part of the body z axis. So ``y = (g / h) T_z_norm R[0:2, 2] - a_h`` is
``(k / m) v_h`` plus a constant per axis (a small thrust misalignment or accelerometer-free
bias), and :func:`fit_drag` regresses ``y`` on ``[v_h, 1]`` for both axes together by least
squares. ``k = m (k / m)``, with the mass from the config. The acceleration is the
Savitzky-Golay derivative of the velocity (centred, no lag). The interval is the slope's
standard error widened by the residuals' integrated autocorrelation time.

**Motor time constant.** The roll and pitch torques of a quad X are fixed sign combinations
of the four motor commands (``actuator_motors``, PX4's order,
:data:`quadtune.core.mixer.ROTOR_SIGNS_XY`); the angular acceleration follows them through
the motors' first-order lag ``tau``: ``omega_dot = K lowpass_tau(torque_cmd) + c`` per axis.
:func:`fit_motor_tau` fits ``tau`` (shared) and ``K, c`` (per axis) by least squares, after a
coarse grid search for ``tau``. In closed loop the commands react to the same gyro noise the
acceleration shows, at once; the caller low-passes both (zero phase) first, so that only the
manoeuvres, not that noise, decide ``tau``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from quadtune.core.errors import LogError
from quadtune.core.mixer import ROTOR_SIGNS_XY
from quadtune.estimate.lag import simulate_lag
from quadtune.estimate.stats import integrated_autocorr_time, t_quantile

F64 = NDArray[np.float64]

__all__ = [
    "DragFit",
    "MotorFit",
    "derivative",
    "fit_drag",
    "fit_motor_tau",
    "motor_torques",
]

G_M_S2 = 9.80665
MIN_DRAG_SAMPLES = 50
TAU_GRID_S = np.geomspace(0.005, 0.3, 24)


@dataclass(frozen=True)
class DragFit:
    """``k / m`` (1/s) with its 95 % interval, and the per-axis constants."""

    drag_per_mass_1_s: float
    ci_1_s: tuple[float, float]
    bias_m_s2: tuple[float, float]
    n_samples: int
    n_eff: float
    r2: float


@dataclass(frozen=True)
class MotorFit:
    """The motors' time constant with its 95 % interval, and the fit's quality."""

    tau_s: float
    ci_s: tuple[float, float]
    n_samples: int
    n_eff: float
    r2: float


def derivative(x: F64, dt_s: float, window_s: float = 0.2) -> F64:
    """Centred Savitzky-Golay (quadratic) derivative along axis 0 of uniformly sampled ``x``."""
    from scipy.signal import savgol_filter

    n = max(int(round(window_s / dt_s)) | 1, 5)
    if x.shape[0] < n:
        raise LogError(f"expected at least {n} samples to differentiate, got {x.shape[0]}")
    return np.asarray(savgol_filter(x, n, 2, deriv=1, delta=dt_s, axis=0))


def _slope_ci(res: F64, design: F64, coef: F64, tau: float) -> tuple[float, float]:
    """95 % interval of ``coef[0]``: the OLS covariance with ``n / tau`` effective samples."""
    n = res.size
    n_eff = max(n / tau, 3.0)
    s2 = float(res @ res) / max(n - design.shape[1], 1)
    cov = np.linalg.pinv(design.T @ design) * s2 * (n / n_eff)
    half = t_quantile(0.975, n_eff - design.shape[1]) * math.sqrt(max(cov[0, 0], 0.0))
    return float(coef[0] - half), float(coef[0] + half)


def fit_drag(vel_h_m_s: F64, acc_h_m_s2: F64, thrust_h_norm: F64, hover_thrust: float) -> DragFit:
    """Fit ``k / m`` from (N, 2) horizontal velocity, acceleration and ``T_z_norm R[0:2, 2]``."""
    v, a, th = (np.asarray(x, float).reshape(-1, 2) for x in (vel_h_m_s, acc_h_m_s2, thrust_h_norm))
    ok = np.isfinite(v).all(1) & np.isfinite(a).all(1) & np.isfinite(th).all(1)
    v, a, th = v[ok], a[ok], th[ok]
    n = v.shape[0]
    if n < MIN_DRAG_SAMPLES:
        raise LogError(f"expected at least {MIN_DRAG_SAMPLES} samples for the drag fit, got {n}")
    if not hover_thrust > 0:
        raise LogError(f"expected a positive hover thrust, got {hover_thrust}")
    y = (G_M_S2 / hover_thrust) * th - a
    # stacked: [y_x; y_y] = [v_x; v_y] c + [1; 0] b_x + [0; 1] b_y
    ys = np.concatenate([y[:, 0], y[:, 1]])
    ones, zeros = np.ones(n), np.zeros(n)
    design = np.column_stack(
        [
            np.concatenate([v[:, 0], v[:, 1]]),
            np.concatenate([ones, zeros]),
            np.concatenate([zeros, ones]),
        ]
    )
    coef, *_ = np.linalg.lstsq(design, ys, rcond=None)
    res = ys - design @ coef
    tau = max(integrated_autocorr_time(res[:n]), integrated_autocorr_time(res[n:]))
    dev = ys - np.concatenate([np.full(n, ys[:n].mean()), np.full(n, ys[n:].mean())])
    sst = float(dev @ dev)
    return DragFit(
        drag_per_mass_1_s=float(coef[0]),
        ci_1_s=_slope_ci(res, design, coef, tau),
        bias_m_s2=(float(coef[1]), float(coef[2])),
        n_samples=n,
        n_eff=2 * n / tau,
        r2=1.0 - float(res @ res) / sst if sst > 0 else math.nan,
    )


def motor_torques(motors_norm: F64) -> F64:
    """(N, 2) roll and pitch torque commands (unscaled) from (N, 4) motor commands."""
    m = np.asarray(motors_norm, float)[:, :4]
    signs = np.asarray(ROTOR_SIGNS_XY)  # (4, 2): x, y signs per rotor
    return np.column_stack([m @ -signs[:, 1], m @ signs[:, 0]])


def _motor_sse(tau: float, cmd: F64, wdot: F64, dt_s: float) -> tuple[float, list[F64]]:
    sse, coefs = 0.0, []
    for j in range(cmd.shape[1]):
        f = simulate_lag(cmd[:, j], dt_s, tau, 0.0, float(cmd[0, j]))
        design = np.column_stack([f, np.ones_like(f)])
        coef, *_ = np.linalg.lstsq(design, wdot[:, j], rcond=None)
        r = wdot[:, j] - design @ coef
        sse += float(r @ r)
        coefs.append(np.asarray(coef, dtype=float))
    return sse, coefs


def fit_motor_tau(torque_cmd: F64, omega_dot: F64, dt_s: float) -> MotorFit:
    """Fit the motors' lag from (N, k) torque commands and angular accelerations."""
    from scipy.optimize import least_squares

    cmd, wdot = np.asarray(torque_cmd, float), np.asarray(omega_dot, float)
    n = cmd.shape[0]
    if n < 10 * MIN_DRAG_SAMPLES:
        raise LogError(f"expected at least {10 * MIN_DRAG_SAMPLES} samples, got {n}")
    sse = [_motor_sse(float(t), cmd, wdot, dt_s)[0] for t in TAU_GRID_S]
    tau0 = float(TAU_GRID_S[int(np.argmin(sse))])
    _, coefs = _motor_sse(tau0, cmd, wdot, dt_s)
    k = cmd.shape[1]

    def resid(p: F64) -> F64:
        out = []
        for j in range(k):
            f = simulate_lag(cmd[:, j], dt_s, p[0], 0.0, float(cmd[0, j]))
            out.append(p[1 + 2 * j] * f + p[2 + 2 * j] - wdot[:, j])
        return np.concatenate(out)

    p0 = np.concatenate([[tau0], np.concatenate(coefs)])
    lo = np.concatenate([[1e-3], np.full(2 * k, -np.inf)])
    hi = np.concatenate([[1.0], np.full(2 * k, np.inf)])
    sol = least_squares(resid, p0, bounds=(lo, hi), xtol=1e-4, ftol=1e-6)
    res = sol.fun
    tau_res = max(integrated_autocorr_time(res[j * n : (j + 1) * n]) for j in range(k))
    n_eff = max(k * n / tau_res, 4.0)
    s2 = float(res @ res) / max(res.size - p0.size, 1)
    cov = np.linalg.pinv(sol.jac.T @ sol.jac) * s2 * (res.size / n_eff)
    half = t_quantile(0.975, n_eff - p0.size) * math.sqrt(max(cov[0, 0], 0.0))
    dev = np.concatenate([wdot[:, j] - wdot[:, j].mean() for j in range(k)])
    t = float(sol.x[0])
    return MotorFit(
        tau_s=t,
        ci_s=(t - half, t + half),
        n_samples=n,
        n_eff=n_eff,
        r2=1.0 - float(res @ res) / float(dev @ dev),
    )
