# PX4's SIH quadrotor (1 kg, 4 x 5 N, linear drag 1 N s/m) on the thesis's 0.4 m circle, for
# `quadtune sitl` (PX4 stand-in) and `quadtune fly` against it. The vehicle starts on the
# ground below initial.pos_ned_m; its true hover thrust is 9.80665 / 20 = 0.490, PX4's
# MPC_THR_HOVER default is 0.5, as on SIH.
vehicle:
  mass_kg: 1.0                  # SIH_MASS
  inertia_kg_m2: [0.025, 0.025, 0.030]  # SIH_IXX, SIH_IYY, SIH_IZZ
  arm_length_m: 0.2828          # rotors 0.2 m from the roll and pitch axes (SIH_L_ROLL/PITCH)
  moment_coeff_m: 0.02          # SIH_Q_MAX / SIH_T_MAX = 0.1 N m / 5 N
  motor_max_thrust_n: 5.0       # SIH_T_MAX
  motor_time_constant_s: 0.05   # SIH_T_TAU

trajectory:
  shape: circle
  center_m: [-0.65, 0.6]
  radius_m: 0.4
  form: distance

movement:
  z_ref_m: 0.85
  v_ref_m_s: 0.3
  direction: cw                 # as flown by the prototype on PX4 SITL
  yaw_mode: fixed
  yaw_deg: 0.0

# Flown on PX4 SIH through fly (benchmarks/bench_fly_px4.py): PX4's attitude loop (MC_ROLL_P 4)
# answers a tilt setpoint as a first-order lag of about 0.25 s; the tilt sent leads by lead_s
# against it, the state is predicted lag_s ahead for what the lead leaves, and the horizontal
# poles stay at 3/s, below the 1.1 Hz oscillation higher gains excite through that loop.
gains:
  k_f: 3.0
  alpha_f: 3.0
  k_z: 4.0
  alpha_z: 4.0

offboard:
  lag_s: 0.15
  lead_s: 0.2
  ki_f: 0.5
  drag_coeff_n_s_m: 1.0         # SIH_KDV: fed forward
  attitude_time_constant_s: 0.170  # PX4's tilt response (identify, tests/data/px4_sih/
  attitude_dead_time_s: 0.087       # sih_excite_short.ulg: roll and pitch means)
  velocity_blend_s: 0.5         # EKF2's velocity is 0.05-0.1 m/s off its position's slope below
                                # 0.5 Hz: the law flies the slope below 0.3 Hz (0.076 -> 0.033 m
                                # estimate RMS at 0.3 m/s)

initial:
  pos_ned_m: [-0.65, 0.0, 0.0]  # on the ground, 0.2 m outside the circle
  euler_deg: [0.0, 0.0, 0.0]

disturbances:
  wind:
    drag_coeff_n_s_m: 1.0       # SIH_KDV

simulation:
  dt_s: 0.001                   # rigid-body integration step
  log_rate_hz: 50.0             # the sitl's ULog rate

sitl:
  rate_loop_hz: 250.0
  position_loop_hz: 50.0
  offboard_warmup_s: 1.0
  px4:                          # as PX4 SITL with SIH reports them; any parameter the sitl models
    MPC_THR_HOVER: 0.5
    MC_ROLL_P: 4.0              # SIH airframe 10040 (not the generic 6.5)
    MC_PITCH_P: 4.0
    COM_OF_LOSS_T: 1.0
    COM_OBL_RC_ACT: 0           # off-board loss: POSCTL
    COM_RC_IN_MODE: 1
    SENS_EN_GPSSIM: 1
    SYS_HITL: 0
