"""The flight record of a :class:`~quadtune.sim.px4.vehicle.Px4Vehicle`, sampled every N ticks.

Columns (NED/FRD, SI; setpoints NaN where not given): ``t_s``, ``pos``, ``vel`` (the truth),
``est_pos``, ``est_vel`` (the estimate PX4's controllers and its telemetry use), ``acc``, ``q``,
``omega``, ``q_sp``, ``thrust_sp`` (normalised collective), ``rate_sp``, ``torque_norm``,
``motors`` (0..1 of max thrust), ``traj_pos``, ``traj_vel``, ``traj_yaw``, ``nav_state``,
``armed``, ``landed``, ``intended`` (the nav_state the user asked for). Events (mode changes,
refusals) are the commander's.
"""

from __future__ import annotations

from typing import Any

import numpy as np

_VECTORS = {
    "pos": 3, "vel": 3, "est_pos": 3, "est_vel": 3, "acc": 3, "q": 4, "omega": 3, "q_sp": 4,
    "rate_sp": 3, "torque_norm": 3, "motors": 4, "traj_pos": 3, "traj_vel": 3,
}  # fmt: skip
_SCALARS = ("t_s", "thrust_sp", "traj_yaw", "nav_state", "armed", "landed", "intended")


class FlightRecord:
    """Rows appended every ``every`` ticks; :meth:`columns` gives them as arrays."""

    def __init__(self, every: int) -> None:
        self.every = every
        self.rows: list[tuple[Any, ...]] = []

    def maybe_add(self, v: Any) -> None:
        """Append the state of ``v`` (a Px4Vehicle) if this tick is one to keep."""
        if v.ticks % self.every:
            return
        sp = v.traj_sp
        self.rows.append(
            (
                v.t_s, v.x[0:3].copy(), v.x[3:6].copy(), v.est_pos_ned_m.copy(),
                v.est_vel_ned_m_s.copy(), v.acc_ned.copy(), v.x[6:10].copy(),
                v.x[10:13].copy(), np.array(v.logged_q_sp, dtype=float), v.rate_sp.copy(),
                v.torque_norm.copy(), v.motors_n / v.mixer.f_max_n, sp.pos_ned_m.copy(),
                sp.vel_ned_m_s.copy(), v.thrust_sp, sp.yaw_rad, v.cmd.nav_state,
                int(v.cmd.armed), int(v.cmd.landed), v.cmd.intended,
            )
        )  # fmt: skip

    def columns(self) -> dict[str, np.ndarray]:
        names = ["t_s", *_VECTORS, *_SCALARS[1:]]
        out: dict[str, np.ndarray] = {}
        for i, name in enumerate(names):
            if name in _VECTORS:
                k = _VECTORS[name]
                out[name] = (
                    np.array([r[i] for r in self.rows], dtype=float).reshape(-1, k)
                    if self.rows
                    else np.zeros((0, k))
                )
            else:
                out[name] = np.array([r[i] for r in self.rows], dtype=float)
        return out
