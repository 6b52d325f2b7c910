"""The live parameters ``fly`` serves (TRJ_*, as component 191) and their changes applied.

:class:`ParamService` builds the served table from the scenario and the parameter map, checks
every PARAM_SET against the map's ranges, and queues each change, accepted or refused;
:meth:`ParamService.apply` applies the queued ones to the scenario and the law at once.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quadtune.core.offboard import OffboardLaw
from quadtune.core.params import Scenario

__all__ = ["ParamChange", "ParamService"]


@dataclass(frozen=True)
class ParamChange:
    """An accepted PARAM_SET (t_s on the adapter clock since start) or a refused one."""

    t_s: float
    name: str
    old: float
    new: float
    accepted: bool
    reason: str = ""


class ParamService:
    """The served parameters; ``clock()`` is the flight's time since start [s]."""

    def __init__(
        self, clock: Callable[[], float], on_event: Callable[[str, int], None] | None = None
    ) -> None:
        self.clock = clock
        self.on_event = on_event or (lambda _m, _level: None)
        self.pmap: dict[str, Any] = {}
        self.server: Any = None
        self.pending: list[ParamChange] = []
        self.changes: list[ParamChange] = []

    def serve(
        self, scenario: Scenario, system: int, map_path: Path | None = None
    ) -> dict[str, float]:
        """Build the server for ``scenario``'s values (``self.server``); the served values."""
        from quadtune.mavlink import offboard as ob
        from quadtune.mavlink.live_params import ranges, served_table
        from quadtune.mavlink.param_server import ParamServer, range_validator
        from quadtune.mavlink.parammap import load_param_map

        self.pmap = {e.name: e for e in load_param_map(map_path)}
        table = served_table(scenario, list(self.pmap.values()))
        check = range_validator(ranges(list(self.pmap.values())))

        def validate(name: str, new: Any, old: Any) -> str | None:
            reason = check(name, new, old)
            if reason is not None:
                self.pending.append(
                    ParamChange(self.clock(), name, float(old), float(new), False, reason)
                )
            return reason

        def on_change(name: str, old: Any, new: Any) -> None:
            self.pending.append(ParamChange(self.clock(), name, float(old), float(new), True))

        self.server = ParamServer(
            table,
            system,
            ob.MAV_COMP_ID_ONBOARD_COMPUTER,
            validate=validate,
            on_change=on_change,
        )
        return {k: float(v) for k, (_t, v) in table.items()}

    def apply(self, scenario: Scenario, law: OffboardLaw | None) -> Scenario:
        """The queued changes, in order: refusals noted, accepted ones into the scenario and
        the law (gains, movement, hover thrust); the scenario after them."""
        from quadtune.mavlink.live_params import scenario_with

        while self.pending:
            ch = self.pending.pop(0)
            self.changes.append(ch)
            if not ch.accepted:
                self.on_event(f"parameter {ch.name}={ch.new:g} refused: {ch.reason}", 4)
                continue
            scenario = scenario_with(scenario, self.pmap[ch.name], ch.new)
            if law is not None:
                law.set_gains(scenario.gains)
                law.set_movement(scenario.movement)
                law.hover_thrust = scenario.trim.hover_thrust or law.hover_thrust
            self.on_event(f"parameter {ch.name}: {ch.old:g} -> {ch.new:g} (applied at once)", 6)
        return scenario
