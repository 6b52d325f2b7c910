# The thesis's vehicle and 0.4 m circle at 1.5 m/s: thesis_circle.yaml with what
# `quadtune design thesis_circle.yaml --speed 1.5 --write` stores (gains, analytic reference
# derivatives, the position-delay prediction). The envelope is 1.528 m/s (tilt binds).
vehicle:
  mass_kg: 1.0
  inertia_kg_m2: [0.011, 0.011, 0.021]
  arm_length_m: 0.17
  moment_coeff_m: 0.016        # lambda: yaw torque per newton of rotor thrust
  motor_max_thrust_n: 6.0
  motor_time_constant_s: 0.03

trajectory:
  shape: circle
  center_m: [-0.65, 0.6]
  radius_m: 0.4
  form: distance               # f = r - R: |grad f| = 1, so F is the signed distance

movement:
  z_ref_m: 0.85                # height above the local origin, positive up
  v_ref_m_s: 1.5
  direction: ccw               # seen from above
  yaw_mode: fixed
  yaw_deg: 0.0

gains:                         # designed: attitude 11.1/s (motor bound), position 3.70/s
  k_f: 3.7037
  k_z: 3.7037
  alpha_f: 3.7037
  alpha_z: 3.7037
  alpha_v: 2.3389
  k_roll: 11.1111
  k_pitch: 11.1111
  k_yaw: 11.1111
  alpha_roll: 11.1111
  alpha_pitch: 11.1111
  alpha_yaw: 11.1111

controller:
  type: structural             # or se3 (the Lee-Leok-McClamroch baseline)
  tilt_max_deg: 35.0
  ref_derivatives: analytic    # filtered numerical derivatives of the references, zero
                               # (the PD form): RMS XY 1.4 mm against 6-12 mm here, or
                               # analytic (exact, from the law; what `quadtune design` writes)
  position_delay_s: 0.03

trim:
  torque_frd_nm: [0.0, 0.0, 0.0]
  hover_thrust: null

initial:                       # 0.5 m high, 0.6 m west of the centre: 0.2 m outside the circle
  pos_ned_m: [-0.65, 0.0, -0.5]
  vel_ned_m_s: [0.0, 0.0, 0.0]
  euler_deg: [0.0, 0.0, 0.0]

simulation:
  model: rigid_body
  duration_s: 30.0
  control_rate_hz: 250.0
  dt_s: 0.001
  log_rate_hz: 50.0
  seed: 1

sensors:
  position:                    # camera + marker over MAVLink, as in the thesis
    rate_hz: 50.0
    pos_noise_std_m: 0.002
    vel_noise_std_m_s: 0.01
    delay_s: 0.02
  attitude:
    rate_hz: 250.0
    angle_noise_std_deg: 0.1
    rate_noise_std_deg_s: 0.5
