"""An in-memory MAVLink peer: a vehicle with PX4's and MAVSDK's parameter quirks, and its link.

:class:`FakeLink` implements :class:`~quadtune.mavlink.link.Link` against a :class:`FakeVehicle`
(loss, duplicates and a fixed seed); every path it covers is also run against a real peer (the
MAVSDK parameter server) in the integration tests.
"""

from __future__ import annotations

import random
from collections import deque
from dataclasses import dataclass, field

from quadtune.mavlink.link import Heartbeat, Message, ParamValue

__all__ = ["FakeParam", "FakeVehicle", "FakeLink"]


@dataclass
class FakeParam:
    """One parameter of a :class:`FakeVehicle`: raw wire bytes and MAV_PARAM_TYPE."""

    raw: bytes
    param_type: int


@dataclass
class FakeVehicle:
    """An in-memory autopilot with the quirks of MAVSDK's ParamServer and PX4.

    It answers only requests aimed at exactly (``system``, ``component``), ignores PARAM_SET for
    unknown names or the wrong type, and can drop replies (``drop``, a probability, seeded),
    duplicate them, or stop answering after ``cut_after_sets`` accepted writes.
    """

    params: dict[str, FakeParam]
    system: int = 1
    component: int = 1
    base_mode: int = 0
    hash_check: bool = True
    drop: float = 0.0
    duplicate: float = 0.0
    seed: int = 0
    cut_after_sets: int | None = None
    sets_received: list[str] = field(default_factory=list)
    _rng: random.Random = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._rng = random.Random(self.seed)

    @property
    def cut(self) -> bool:
        return self.cut_after_sets is not None and len(self.sets_received) >= self.cut_after_sets

    def value_msg(self, name: str) -> ParamValue:
        names = list(self.params)
        p = self.params[name]
        return ParamValue(
            name, p.raw, p.param_type, len(names), names.index(name), self.system, self.component
        )

    def heartbeat(self) -> Heartbeat:
        return Heartbeat(self.system, self.component, 2, 12, self.base_mode)  # quadrotor, PX4

    def handle(self, kind: str, system: int, component: int, **kw: object) -> list[Message]:
        """Process one request; return the replies (before loss and duplication)."""
        if self.cut or (system, component) != (self.system, self.component):
            return []
        if kind == "list":
            out: list[Message] = [self.value_msg(n) for n in self.params]
            if self.hash_check:
                out.insert(0, ParamValue("_HASH_CHECK", b"\x12\x34\x56\x78", 6, len(out), -1, 1, 1))
            return out
        if kind == "read":
            name, index = str(kw["name"]), int(kw["index"])  # type: ignore[call-overload]
            if index >= 0:
                names = list(self.params)
                return [self.value_msg(names[index])] if index < len(names) else []
            return [self.value_msg(name)] if name in self.params else []
        if kind == "set":
            name, raw, ptype = str(kw["name"]), kw["raw"], kw["param_type"]
            if name not in self.params or self.params[name].param_type != ptype:
                return []
            self.sets_received.append(name)
            self.params[name] = FakeParam(bytes(raw), int(ptype))  # type: ignore[call-overload]
            return [] if self.cut else [self.value_msg(name)]
        return []

    def lossy(self, replies: list[Message]) -> list[Message]:
        out: list[Message] = []
        for m in replies:
            if self._rng.random() < self.drop:
                continue
            out.append(m)
            if self._rng.random() < self.duplicate:
                out.append(m)
        return out


class FakeLink:
    """A :class:`Link` wired to a :class:`FakeVehicle`; replies are queued, never delayed."""

    def __init__(self, vehicle: FakeVehicle, heartbeat_every: int = 5) -> None:
        self.vehicle = vehicle
        self.sent: list[tuple[str, dict[str, object]]] = []
        self._queue: deque[Message] = deque([vehicle.heartbeat()])
        self._heartbeat_every = heartbeat_every
        self._recvs = 0

    def _do(self, kind: str, system: int, component: int, **kw: object) -> None:
        self.sent.append((kind, dict(system=system, component=component, **kw)))
        self._queue.extend(self.vehicle.lossy(self.vehicle.handle(kind, system, component, **kw)))

    def send_heartbeat(self) -> None:
        self.sent.append(("heartbeat", {}))

    def request_list(self, system: int, component: int) -> None:
        self._do("list", system, component)

    def request_read(self, system: int, component: int, name: str = "", index: int = -1) -> None:
        self._do("read", system, component, name=name, index=index)

    def send_set(self, system: int, component: int, name: str, raw: bytes, param_type: int) -> None:
        self._do("set", system, component, name=name, raw=raw, param_type=param_type)

    def recv(self, timeout_s: float) -> Message | None:
        self._recvs += 1
        if self._recvs % self._heartbeat_every == 0 and not self.vehicle.cut:
            return self.vehicle.heartbeat()
        if self._queue:
            return self._queue.popleft()
        return None  # nothing in flight: a real link would wait timeout_s, the fake does not

    def close(self) -> None:
        pass
