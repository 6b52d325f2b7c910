# The thesis's flight (docs/control-law.md section 9, thesis 4.2.3): a 0.4 m circle centred at
# x = -0.65 m (north), y = 0.6 m (east), at 0.85 m height and 0.3 m/s, flown by the
# structural-synthesis law on the full rigid body, with mocap-like sensors.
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
  v_ref_m_s: 0.3
  direction: ccw               # seen from above
  yaw_mode: fixed
  yaw_deg: 0.0

gains:                         # the thesis's flight gains (1/s)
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
  type: structural             # or se3 (the Lee-Leok-McClamroch baseline)
  tilt_max_deg: 35.0
  ref_derivatives: filtered    # filtered numerical derivatives of the references, zero
                               # (the PD form): RMS XY 1.4 mm against 6-12 mm here, or
                               # analytic (exact, from the law; what `quadtune design` writes)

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
