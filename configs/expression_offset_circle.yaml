# The thesis's circle written as a formula in x (north) and y (east). The squared form has
# grad f = 0 at the centre, which the law cannot fly through; and F = f is about 2 R times
# the distance near the path, so the same gains give a different transient than r - R.
trajectory:
  shape: expression
  expression: "(x + 0.65)**2 + (y - 0.6)**2 - 0.16"
  bounds_m: [-3.0, 3.0, -3.0, 3.0]
controller:
  type: structural
initial:
  pos_ned_m: [-0.65, 0.0, -0.5]
simulation:
  duration_s: 30.0
