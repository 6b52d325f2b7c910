# The thesis's simulation (Fig. 2): a circle of 0.2 m radius at 0.5 m height, flown on the
# thesis's own model (thesis 1.1.1, as printed) with perfect sensors.
trajectory:
  shape: circle
  center_m: [0.0, 0.0]
  radius_m: 0.2
movement:
  z_ref_m: 0.5
  v_ref_m_s: 0.3                # with controller.ref_derivatives: zero (the PD form) this tight
                                # circle is lost at this speed (thesis 4.1); 0.15 m/s still works
initial:
  pos_ned_m: [0.5, 0.3, 0.0]     # on the ground, off the circle
simulation:
  model: thesis
  duration_s: 20.0
  control_rate_hz: 250.0
  dt_s: 0.001
