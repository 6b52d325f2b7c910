"""Facts about PX4 itself, written once: modes, nav_state names, off-board rules, parameters.

- :mod:`.nav_state`: ``vehicle_status.nav_state`` numbers and names, arming states (pure data).
- :mod:`.modes`: HEARTBEAT/DO_SET_MODE custom modes, ``(main << 16) | (sub << 24)``, with
  pymavlink's PX4 mode numbers, and their nav_state.
- :mod:`.rules`: the commander rules an off-board client meets (setpoint stream, off-board loss,
  which modes are available in flight and what PX4 fails over to).
- :mod:`.param_meta`: PX4's own parameter metadata (type, default, min, max, unit), bundled
  from the PX4 build named in :data:`.param_meta.PX4_VERSION`.
- :mod:`.sih`: the parameter values of PX4 SITL with its SIH quadrotor (``run-sih``).

No IO beyond reading the bundled metadata; used by ``sitl``, ``fly``, the fakes and the log
writers.
"""
