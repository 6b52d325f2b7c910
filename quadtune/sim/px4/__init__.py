"""A PX4-like flight stack around the rigid body: what ``quadtune sitl`` flies.

- :mod:`.attitude`: PX4's quaternion attitude P loop and rate PID (``mc_att_control``,
  ``mc_rate_control``), torque normalised as PX4's allocator does.
- :mod:`.position`: PX4's cascaded position/velocity controller (``mc_pos_control``).
- :mod:`.commander`: arming, modes, OFFBOARD rules, land detection.
- :mod:`.vehicle`: the whole vehicle stepped in simulated time, and its flight record.

Pure math on floats and small numpy arrays; no IO.
"""
