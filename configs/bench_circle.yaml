# Benchmark scenario (benchmarks/bench_sim.py): the thesis's circle flight (docs/control-law.md section 9)
# on the rigid-body model with perfect sensing, to compare quadtune's simulator with RotorPy's
# on the same task. Keys are the field names of quadtune.core.params; everything that matters
# is written out, so a change of a default does not change the benchmark.
#
# Frames: x north, y east in PX4's local frame (m); z_ref_m is height above the origin,
# positive up.

vehicle:
  mass_kg: 1.0
  inertia_kg_m2: [0.011, 0.011, 0.021]
  arm_length_m: 0.17
  moment_coeff_m: 0.016          # lambda: yaw torque per newton of rotor thrust
  motor_max_thrust_n: 6.0
  motor_time_constant_s: 0.03

trajectory:
  shape: circle
  center_m: [-0.65, 0.6]         # x north, y east (m)
  radius_m: 0.4
  form: distance                 # f = r - R, so F is the signed distance (m)

movement:
  z_ref_m: 0.85                  # height above the origin, positive up (m)
  v_ref_m_s: 0.3                 # tangential speed along the circle (m/s)
  direction: ccw                 # seen from above
  yaw_mode: fixed
  yaw_deg: 0.0

gains:                           # the thesis's flight gains (1/s)
  k_f: 2.06
  k_z: 1.3
  alpha_f: 2.07
  alpha_z: 1.31
  alpha_v: 3.0
  k_roll: 5.0
  k_pitch: 5.0
  k_yaw: 5.0
  alpha_roll: 5.1
  alpha_pitch: 5.1
  alpha_yaw: 5.1

controller:
  type: structural
  tilt_max_deg: 35.0
  # Filtered numerical derivatives of the attitude references; the benchmark also flies the
  # PD form (zero) through an override and prints both.
  ref_derivatives: filtered
  ref_filter_tau_s: 0.05

initial:                         # 0.2 m outside the circle (west of it) and 0.35 m low, at rest
  pos_ned_m: [-0.65, 0.0, -0.5]
  vel_ned_m_s: [0.0, 0.0, 0.0]
  euler_deg: [0.0, 0.0, 0.0]
  omega_frd_rad_s: [0.0, 0.0, 0.0]

simulation:
  model: rigid_body
  duration_s: 20.0
  control_rate_hz: 500.0
  # 2 ms: one RK4 step per control period. Halving it to 1 ms moves the steady RMS XY error
  # by under 0.1 um (filtered) and 0.3 um (zero) and costs 30-60 % more wall time, so the
  # integration error is far below the tracking error at 2 ms.
  dt_s: 0.002
  log_rate_hz: 50.0
  seed: 0

# No noise, no delay, sampled at the control rate: the controller sees the true state, as
# RotorPy's SE3Control does in the comparison.
sensors:
  position:
    rate_hz: 500.0
    pos_noise_std_m: 0.0
    vel_noise_std_m_s: 0.0
    delay_s: 0.0
  attitude:
    rate_hz: 500.0
    angle_noise_std_deg: 0.0
    rate_noise_std_deg_s: 0.0
    delay_s: 0.0

disturbances:
  com_offset_frd_m: [0.0, 0.0, 0.0]
  wind:
    mean_ned_m_s: [0.0, 0.0, 0.0]
    gust_std_m_s: 0.0
    drag_coeff_n_s_m: 0.0
