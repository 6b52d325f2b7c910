"""The simulated PX4 vehicle: rigid body, PX4-like controllers and commander, in simulated time.

:class:`Px4Vehicle` advances by one rate-loop tick (``sitl.rate_loop_hz``) per :meth:`tick`:
the commander's rules, the flight mode's setpoint (position loop every
``rate_loop_hz / position_loop_hz`` ticks), attitude and rate control, mixing, then the rigid
body integrated in ``simulation.dt_s`` steps with a flat ground at down = 0.

Estimate: PX4's controllers, its land detector's speeds and its telemetry see the estimate
(:mod:`.estimator`, SIH-like EKF2 error by default), not the truth; the record keeps both.

Thrust: a normalised collective ``t`` (PX4's thrust setpoint, the OFFBOARD attitude thrust)
gives ``t * 4 * motor_max_thrust_n`` newtons, as SIH's linear motors do, so a vehicle whose real
hover fraction differs from MPC_THR_HOVER shows the mismatch under OFFBOARD attitude control.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from quadtune.core import frames
from quadtune.core.mixer import Mixer
from quadtune.core.params import G_M_S2, Px4, Scenario
from quadtune.px4 import rules
from quadtune.sim.plant import RigidBody, VehicleState
from quadtune.sim.px4 import commander as cm
from quadtune.sim.px4.attitude import AttitudeControl, RateControl
from quadtune.sim.px4.estimator import SIH_EKF2, Estimator, EstimatorModel
from quadtune.sim.px4.position import PositionControl, Setpoint, attitude_from_thrust
from quadtune.sim.px4.record import FlightRecord

TAKEOFF_DONE_M = 0.1  # AUTO_TAKEOFF switches to HOLD this close to its height
WANT_TAKEOFF_M = 0.2  # a position setpoint this far above the ground starts a takeoff
WANT_TAKEOFF_M_S = 0.3  # or an upward velocity setpoint this fast
D_CUTOFF_HZ = 30.0  # low-pass on the rate derivative (PX4's D-term filter)
ACC_CUTOFF_HZ = 10.0  # low-pass on the estimated acceleration (the velocity D term)


@dataclass(frozen=True)
class AttitudeTarget:
    """An OFFBOARD attitude/rate setpoint (SET_ATTITUDE_TARGET, decoded; None = ignored)."""

    q_ned_frd: tuple[float, float, float, float] | None
    body_rates_frd_rad_s: tuple[float | None, float | None, float | None]
    thrust_norm: float | None


def _lpf_alpha(cutoff_hz: float, dt_s: float) -> float:
    return dt_s / (dt_s + 1.0 / (2.0 * math.pi * cutoff_hz))


class Px4Vehicle:
    """A PX4-flown quadrotor; inputs are commands and setpoints, outputs its state and record."""

    def __init__(
        self,
        scenario: Scenario,
        record_rate_hz: float | None = None,
        estimator: EstimatorModel = SIH_EKF2,
        setup: rules.Setup = rules.RUN_SIH_DEFAULT,
        seed: int = 0,
    ) -> None:
        self.scenario = s = scenario
        self.p = p = s.sitl.px4
        self.mixer = Mixer(s.vehicle)
        self.body = RigidBody(s)
        self.att = AttitudeControl(p)
        self.rate = RateControl(p)
        self.pos_ctl = PositionControl(p)
        self.cmd = cm.Commander(p, warmup_s=s.sitl.offboard_warmup_s, setup=setup)
        self.dt_s = 1.0 / s.sitl.rate_loop_hz
        self.estimator = Estimator(estimator, self.dt_s, seed)
        self.substeps = max(1, round(self.dt_s / s.simulation.dt_s))
        self.h_s = self.dt_s / self.substeps
        self.pos_every = max(1, round(s.sitl.rate_loop_hz / s.sitl.position_loop_hz))
        yaw0 = math.radians(s.initial.euler_deg[2])
        q0 = frames.quat_from_euler([0.0, 0.0, yaw0])
        x0, y0 = s.initial.pos_ned_m[0], s.initial.pos_ned_m[1]
        start = VehicleState((x0, y0, 0.0), (0.0, 0.0, 0.0), tuple(q0), (0.0, 0.0, 0.0))
        self.x = self.body.initial(start)
        self.est_pos_ned_m = self.x[0:3].copy()
        self.est_vel_ned_m_s = self.x[3:6].copy()
        self.t_s = 0.0
        self.ticks = 0
        self.q_sp = q0.copy()
        self.thrust_sp = 0.0
        self.rate_sp = np.zeros(3)
        self.torque_norm = np.zeros(3)
        self.motors_n = np.zeros(4)
        self.yaw_sp = yaw0
        self.hold_ned_m = np.array([x0, y0, 0.0])
        self.traj_sp = Setpoint()
        self.offboard_pos: Setpoint | None = None
        self.offboard_att: AttitudeTarget | None = None
        # attitude targets on their way to the attitude loop: (time due, target)
        self._att_queue: deque[tuple[float, AttitudeTarget]] = deque()
        self._att_delay_s = s.sitl.attitude_delay_s
        self._mode_seen = -1
        self._omega_prev = np.zeros(3)
        self._ang_acc = np.zeros(3)
        self._vel_prev = np.zeros(3)
        self.acc_ned = np.zeros(3)
        self._a_d = _lpf_alpha(D_CUTOFF_HZ, self.dt_s)
        self._a_acc = _lpf_alpha(ACC_CUTOFF_HZ, self.dt_s)
        rec_hz = record_rate_hz or s.simulation.log_rate_hz
        self.record = FlightRecord(max(1, round(s.sitl.rate_loop_hz / rec_hz)))

    # --- state -------------------------------------------------------------------------------

    @property
    def pos_ned_m(self) -> np.ndarray:
        return self.x[0:3]

    @property
    def vel_ned_m_s(self) -> np.ndarray:
        return self.x[3:6]

    @property
    def q_ned_frd(self) -> np.ndarray:
        return self.x[6:10]

    @property
    def omega_frd_rad_s(self) -> np.ndarray:
        return self.x[10:13]

    @property
    def landed_state(self) -> int:
        """MAV_LANDED_STATE: 1 on ground, 2 in air, 3 taking off, 4 landing."""
        if self.cmd.landed:
            return 1
        return {cm.NAV_AUTO_TAKEOFF: 3, cm.NAV_AUTO_LAND: 4}.get(self.cmd.nav_state, 2)

    @property
    def hover_thrust_true(self) -> float:
        """The normalised thrust that really balances gravity."""
        return self.scenario.vehicle.mass_kg * G_M_S2 / self.mixer.max_thrust_n

    def apply_params(self, p: Px4) -> None:
        """New PX4 parameters, live: gains change, integrators and state carry over."""
        rate_int, vel_int = self.rate.integral.copy(), self.pos_ctl.vel_int.copy()
        self.p = p
        self.att, self.rate, self.pos_ctl = AttitudeControl(p), RateControl(p), PositionControl(p)
        self.rate.integral = np.clip(rate_int, -self.rate.int_lim, self.rate.int_lim)
        self.pos_ctl.vel_int = vel_int
        self.cmd.p = p

    # --- inputs ------------------------------------------------------------------------------

    def takeoff(self, height_m: float | None, source: str) -> int:
        """NAV_TAKEOFF to ``height_m`` above the start (None: MIS_TAKEOFF_ALT)."""
        h = self.p.MIS_TAKEOFF_ALT if height_m is None or not math.isfinite(height_m) else height_m
        if h <= 0.0:
            return cm.DENIED
        if not self.cmd.landed:
            self.cmd.say(self.t_s, f"takeoff refused: already flying (from {source})", 4)
            return cm.DENIED
        est = self.est_pos_ned_m
        self.hold_ned_m = np.array([est[0], est[1], est[2] - h])
        self._mode_seen = cm.NAV_AUTO_TAKEOFF  # keep this target rather than re-capture
        return self.cmd.set_mode(self.t_s, cm.NAV_AUTO_TAKEOFF, source)

    def set_position_target(self, sp: Setpoint) -> None:
        """An OFFBOARD trajectory setpoint (SET_POSITION_TARGET_LOCAL_NED)."""
        self.offboard_pos, self.offboard_att = sp, None
        self._att_queue.clear()
        self.cmd.note_setpoint(self.t_s)

    def set_attitude_target(self, target: AttitudeTarget) -> None:
        """An OFFBOARD attitude or rate setpoint (SET_ATTITUDE_TARGET); it reaches the
        attitude loop ``sitl.attitude_delay_s`` later (the commander counts it at once)."""
        self.offboard_pos = None
        if self._att_delay_s > 0.0:
            self._att_queue.append((self.t_s + self._att_delay_s, target))
        else:
            self.offboard_att = target
        self.cmd.note_setpoint(self.t_s)

    @property
    def logged_q_sp(self) -> np.ndarray:
        """The attitude setpoint as PX4 logs it (vehicle_attitude_setpoint): an off-board
        target on arrival, before ``sitl.attitude_delay_s``; otherwise the one flown."""
        for _, target in reversed(self._att_queue):
            if target.q_ned_frd is not None and self.cmd.nav_state == cm.NAV_OFFBOARD:
                return np.asarray(target.q_ned_frd, dtype=float)
        return np.asarray(self.q_sp, dtype=float)

    def _due_attitude(self) -> None:
        q = self._att_queue
        while q and q[0][0] <= self.t_s + 1e-9:
            self.offboard_att = q.popleft()[1]

    # --- the loop ----------------------------------------------------------------------------

    def tick(self) -> None:
        """Advance by one rate-loop period."""
        height = -float(self.x[2])
        self.cmd.update(self.t_s, height, tuple(self.est_vel_ned_m_s), self.thrust_sp)
        if self.cmd.nav_state != self._mode_seen:
            self._enter_mode(self.cmd.nav_state)
        if self.ticks % self.pos_every == 0:
            self._outer_loop(self.dt_s * self.pos_every)
        if self.cmd.armed:
            self._inner_loop()
        else:
            self.thrust_sp, self.rate_sp[:] = 0.0, 0.0
            self.torque_norm[:] = 0.0
            self.motors_n[:] = 0.0
            self.rate.reset()
            self.pos_ctl.reset_integral()
        motors = self.motors_n.tolist()
        for _ in range(self.substeps):
            self.x = self.body.step(self.t_s, self.x, motors, self.h_s)
            self._ground()
        self._estimate()
        self.estimator.step(self.cmd.landed)
        self.est_pos_ned_m = self.estimator.position(self.x[0:3])
        self.est_vel_ned_m_s = self.estimator.velocity(self.x[3:6])
        self.ticks += 1
        self.t_s = self.ticks * self.dt_s
        self.record.maybe_add(self)

    def _enter_mode(self, nav: int) -> None:
        """Capture the hold point and heading when a mode starts."""
        if nav != cm.NAV_AUTO_TAKEOFF:
            self.hold_ned_m = self.est_pos_ned_m.copy()
        self.yaw_sp = float(frames.euler_from_quat_s(*self.q_ned_frd)[2])
        self._mode_seen = nav

    def _mode_setpoint(self) -> Setpoint | None:
        """The position controller's setpoint in the current mode (None: attitude OFFBOARD)."""
        nav = self.cmd.nav_state
        if nav == cm.NAV_OFFBOARD:
            if self.offboard_pos is None:
                return None
            sp = self.offboard_pos
            if math.isfinite(sp.yaw_rad):
                self.yaw_sp = sp.yaw_rad
            return sp
        if nav == cm.NAV_AUTO_LAND:
            h = self.hold_ned_m
            return Setpoint(
                np.array([h[0], h[1], np.nan]), np.array([0.0, 0.0, self.p.MPC_LAND_SPEED])
            )
        z_est = float(self.est_pos_ned_m[2])
        if nav == cm.NAV_AUTO_TAKEOFF and abs(z_est - self.hold_ned_m[2]) < TAKEOFF_DONE_M:
            self.cmd.enter(self.t_s, cm.NAV_AUTO_LOITER, "takeoff complete")
            self._mode_seen = cm.NAV_AUTO_LOITER  # hold at the takeoff height, not where it is
        return Setpoint(self.hold_ned_m.copy(), np.zeros(3))

    def _wants_takeoff(self, sp: Setpoint) -> bool:
        z_sp, vz_sp = float(sp.pos_ned_m[2]), float(sp.vel_ned_m_s[2])
        up = math.isfinite(z_sp) and z_sp < float(self.est_pos_ned_m[2]) - WANT_TAKEOFF_M
        return up or (math.isfinite(vz_sp) and vz_sp < -WANT_TAKEOFF_M_S)

    def _outer_loop(self, dt_s: float) -> None:
        sp = self._mode_setpoint()
        if sp is None:  # OFFBOARD attitude: the client's setpoint, applied in _inner_loop
            self.traj_sp = Setpoint()  # no trajectory setpoint, as in PX4
            return
        self.traj_sp = sp
        if self.cmd.landed and not self._wants_takeoff(sp):
            self.q_sp = frames.quat_from_euler([0.0, 0.0, self.yaw_sp])
            self.thrust_sp = 0.0  # PX4 keeps the motors at idle until a takeoff is asked for
            self.pos_ctl.reset_integral()
            return
        up_max = (
            self.p.MPC_TKO_SPEED
            if self.cmd.nav_state == cm.NAV_AUTO_TAKEOFF
            else self.p.MPC_Z_VEL_MAX_UP
        )
        thr = self.pos_ctl.update(
            self.est_pos_ned_m, self.est_vel_ned_m_s, self.acc_ned, sp, dt_s, up_max,
            integrate=not self.cmd.landed,
        )  # fmt: skip
        self.q_sp, self.thrust_sp = attitude_from_thrust(thr, self.yaw_sp)

    def _inner_loop(self) -> None:
        yawspeed = math.nan
        self._due_attitude()
        att = self.offboard_att if self.cmd.nav_state == cm.NAV_OFFBOARD else None
        if att is not None:
            if att.thrust_norm is not None:
                self.thrust_sp = min(1.0, max(0.0, att.thrust_norm))
            if att.q_ned_frd is None:  # body-rate control
                self.rate_sp = np.array(
                    [r if r is not None else 0.0 for r in att.body_rates_frd_rad_s]
                )
            else:
                self.q_sp = np.asarray(att.q_ned_frd, dtype=float)
                yaw_rate = att.body_rates_frd_rad_s[2]
                yawspeed = yaw_rate if yaw_rate is not None else math.nan
        if att is None or att.q_ned_frd is not None:
            self.rate_sp = self.att.update(self.q_ned_frd, self.q_sp, yawspeed)
        torque = self.rate.update(
            self.omega_frd_rad_s, self.rate_sp, self._ang_acc, self.dt_s, self.cmd.landed
        )
        self.torque_norm = np.clip(torque, -1.0, 1.0)
        tq = self.torque_norm * self.mixer.torque_scale_frd_nm
        motors, saturated = self.mixer.mix(float(tq[0]), float(tq[1]), float(tq[2]),
                                           self.thrust_sp * self.mixer.max_thrust_n)  # fmt: skip
        self.rate.set_saturation(self.torque_norm, saturated or bool(np.any(np.abs(torque) >= 1.0)))
        self.motors_n = np.asarray(motors)

    def _ground(self) -> None:
        """A flat, rigid ground at down = 0: no sinking; resting on it with too little thrust."""
        x = self.x
        if x[2] < 0.0:
            return
        x[2] = 0.0
        if x[5] > 0.0:
            x[5] = 0.0
        if float(np.sum(x[13:17])) < self.scenario.vehicle.mass_kg * G_M_S2:
            x[3:6] = 0.0
            x[10:13] = 0.0
            yaw = frames.euler_from_quat_s(*x[6:10])[2]
            x[6:10] = frames.quat_from_euler([0.0, 0.0, yaw])

    def _estimate(self) -> None:
        """Filtered angular and linear accelerations (what PX4's estimators provide)."""
        omega, vel = self.x[10:13], self.x[3:6]
        raw = (omega - self._omega_prev) / self.dt_s
        self._ang_acc += self._a_d * (raw - self._ang_acc)
        acc = (vel - self._vel_prev) / self.dt_s
        self.acc_ned += self._a_acc * (acc - self.acc_ned)
        self._omega_prev, self._vel_prev = omega.copy(), vel.copy()
