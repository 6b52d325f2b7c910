"""The off-board flight ``fly`` runs on a MAVLink link, in small parts.

:mod:`~quadtune.offboard.pump` receives from the link and keeps what is known about the
vehicle (and our own heartbeat going); :mod:`~quadtune.offboard.vehicle_params` reads PX4's
parameters through it; :mod:`~quadtune.offboard.param_service` serves the live TRJ_*
parameters and applies their changes; :mod:`~quadtune.offboard.setpoints` sends the law's
setpoints; :mod:`~quadtune.offboard.modes` asks PX4 for a mode and confirms it;
:mod:`~quadtune.offboard.flight` joins them into one :class:`~quadtune.offboard.flight.Flight`.
The phases and stops of a flight are the ``fly`` command's (:mod:`quadtune.commands.fly`).
"""
