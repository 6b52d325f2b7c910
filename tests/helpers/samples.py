"""Names of the PX4 sample logs (in ``tests/data/ulog-samples/``), one place for all tests."""

V116 = "px4v1.16_real_quad_offboard_hover_gps_interference.ulg"  # new format, real hover
V115 = "px4v1.15dev_sitl_quad_takeoff_loiter_rtl.ulg"  # new format SITL, no long hover
V18 = "px4v1.8dev_sitl_quad_posctl_hover_old_actuator_controls.ulg"  # old format, hover
V19 = "px4v1.9beta_real_quad_mission_motor_failure_crash.ulg"  # old trajectory_setpoint, crash
BENCH = "px4v1.6era_real_bench_unarmed_dropouts.ulg"  # never armed, the largest file
APPENDED = "px4v1.6dev_appended_data_multiple.ulg"  # has_data_appended
GOOD = (V116, V115, V18, V19)
