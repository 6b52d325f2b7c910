# A rounded square (superellipse |u/a|^4 + |v/b|^4 = 1) with a slower, higher east half:
# z_ref and v_ref are piecewise constant over regions; the first region that contains the
# point wins.
trajectory:
  shape: superellipse
  center_m: [0.0, 0.0]
  semi_axes_m: [1.0, 1.0]
  exponent: 4.0
movement:
  z_ref_m: 1.0
  v_ref_m_s: 0.5
  regions:
    - kind: halfplane          # east half: normal . p >= offset
      normal: [0.0, 1.0]
      offset_m: 0.0
      z_ref_m: 1.3
      v_ref_m_s: 0.3
initial:
  pos_ned_m: [0.0, -1.5, -0.5]
simulation:
  duration_s: 30.0
