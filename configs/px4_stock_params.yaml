# Config field -> PX4 parameter map for a stock PX4 (no TRJ_* module on board), as flown by
# `quadtune fly`, which serves the TRJ_* gains itself on component 191. Only PX4's own
# parameters are written to the autopilot; format as in px4_params.yaml.
params:
  # Stock PX4 hover thrust, normalised 0..1 (PX4's own limits are 0.1..0.8).
  - {name: MPC_THR_HOVER, field: trim.hover_thrust, type: REAL32, unit: "1", min: 0.1, max: 0.8}
