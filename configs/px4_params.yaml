# Config field -> PX4 parameter map used by `quadtune upload` (README: "The parameter map").
#
# Each entry maps one config field (an attribute path, with [i] for a vector element) to one
# PX4 parameter. `type` is REAL32 or INT32 (INT32 goes out bytewise, as PX4 expects); `min`/`max`
# are inclusive limits checked before anything is written; `values` turns a config choice into
# the number the vehicle stores. A field that is null in the config (hover_thrust "not set") is
# skipped and reported. Names are at most 16 characters.
params:
  # Position-controller gains (docs/control-law.md section 3), 1/s.
  - {name: TRJ_K_F, field: gains.k_f, type: REAL32, unit: 1/s, min: 0.01, max: 50.0}
  - {name: TRJ_K_Z, field: gains.k_z, type: REAL32, unit: 1/s, min: 0.01, max: 50.0}
  - {name: TRJ_A_F, field: gains.alpha_f, type: REAL32, unit: 1/s, min: 0.01, max: 50.0}
  - {name: TRJ_A_Z, field: gains.alpha_z, type: REAL32, unit: 1/s, min: 0.01, max: 50.0}
  - {name: TRJ_A_V, field: gains.alpha_v, type: REAL32, unit: 1/s, min: 0.01, max: 50.0}
  # Attitude-controller gains (docs/control-law.md section 4), 1/s.
  - {name: TRJ_K_ROLL, field: gains.k_roll, type: REAL32, unit: 1/s, min: 0.01, max: 100.0}
  - {name: TRJ_K_PITCH, field: gains.k_pitch, type: REAL32, unit: 1/s, min: 0.01, max: 100.0}
  - {name: TRJ_K_YAW, field: gains.k_yaw, type: REAL32, unit: 1/s, min: 0.01, max: 100.0}
  - {name: TRJ_A_ROLL, field: gains.alpha_roll, type: REAL32, unit: 1/s, min: 0.01, max: 100.0}
  - {name: TRJ_A_PITCH, field: gains.alpha_pitch, type: REAL32, unit: 1/s, min: 0.01, max: 100.0}
  - {name: TRJ_A_YAW, field: gains.alpha_yaw, type: REAL32, unit: 1/s, min: 0.01, max: 100.0}
  # Preflight torque trims, FRD body axes, N*m.
  - {name: TRJ_TRIM_X, field: "trim.torque_frd_nm[0]", type: REAL32, unit: N*m, min: -0.5, max: 0.5}
  - {name: TRJ_TRIM_Y, field: "trim.torque_frd_nm[1]", type: REAL32, unit: N*m, min: -0.5, max: 0.5}
  - {name: TRJ_TRIM_Z, field: "trim.torque_frd_nm[2]", type: REAL32, unit: N*m, min: -0.5, max: 0.5}
  # References: height above the local origin (positive up) and speed along the path.
  - {name: TRJ_Z_REF, field: movement.z_ref_m, type: REAL32, unit: m, min: 0.0, max: 100.0}
  - {name: TRJ_V_REF, field: movement.v_ref_m_s, type: REAL32, unit: m/s, min: 0.0, max: 10.0}
  # Stock PX4 hover thrust, normalised 0..1 (PX4's own limits are 0.1..0.8).
  - {name: MPC_THR_HOVER, field: trim.hover_thrust, type: REAL32, unit: "1", min: 0.1, max: 0.8}
  # Direction of travel seen from above (sigma in docs/control-law.md section 3): ccw -> +1, cw -> -1.
  - {name: TRJ_DIR, field: movement.direction, type: INT32, unit: "-", min: -1, max: 1,
     values: {ccw: 1, cw: -1}}
