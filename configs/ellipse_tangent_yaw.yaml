# An ellipse 1.2 m x 0.6 m, rotated 30 deg, flown clockwise with the nose along the tangent and
# the speed lowered by curvature (docs/control-law.md section 8). A demanding case: the yaw turns
# at the tips saturate the motors for about 5.5 s of the 30 s (simulate warns), so the measured
# settle time is far above the guaranteed one.
trajectory:
  shape: ellipse
  center_m: [0.0, 0.0]
  semi_axes_m: [1.2, 0.6]
  rotation_deg: 30.0
movement:
  z_ref_m: 1.0
  v_ref_m_s: 0.8
  direction: cw
  yaw_mode: tangent
  adaptive_speed: true
  lateral_accel_fraction: 0.3
initial:
  pos_ned_m: [-1.5, 0.0, -0.5]      # off the centre, where grad f = 0
  euler_deg: [0.0, 0.0, 0.0]
simulation:
  duration_s: 30.0
