# A 20 s hover at 1 m with the centre of mass 5 mm forward of the rotor centre (body x) and no
# trim: the constant pitch torque -r_x m g leaves the static attitude error of thesis Fig. 4.
# The "path" is an east-west line through the origin with v_ref = 0, so the hover holds
# position across the line (north), which is where the disturbance pushes (yaw 0).
trajectory:
  shape: line
  point_m: [0.0, 0.0]
  heading_deg: 90.0
movement:
  z_ref_m: 1.0
  v_ref_m_s: 0.0
  yaw_mode: fixed
  yaw_deg: 0.0
trim:
  torque_frd_nm: [0.0, 0.0, 0.0]
disturbances:
  com_offset_frd_m: [0.005, 0.0, 0.0]
initial:
  pos_ned_m: [0.0, 0.0, -1.0]
simulation:
  model: rigid_body
  duration_s: 20.0
  control_rate_hz: 250.0
  dt_s: 0.001
  log_rate_hz: 50.0
  seed: 7
sensors:
  position: {rate_hz: 50.0, pos_noise_std_m: 0.002, vel_noise_std_m_s: 0.01}
  attitude: {rate_hz: 250.0, angle_noise_std_deg: 0.1, rate_noise_std_deg_s: 0.5}
