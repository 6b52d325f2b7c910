"""An in-memory MAVLink peer: a vehicle with PX4's and MAVSDK's parameter quirks, and its link.

:class:`FakeLink` implements :class:`~quadtune.mavlink.link.Link` against a :class:`FakeVehicle`
(loss, duplicates and a fixed seed) with the real link's timing: heartbeats at their period,
replies after a latency, ``recv`` waiting in wall time. Every path it covers is also run against
a real peer (the MAVSDK parameter server) in the integration tests.
"""

from __future__ import annotations

import heapq
import math
import random
import time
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

    def __setattr__(self, name: str, value: object) -> None:
        if name == "base_mode":  # remember when it changed: a heartbeat tells the state it had
            history = self.__dict__.setdefault("_modes", [])
            history.append((time.monotonic(), value))
        super().__setattr__(name, value)

    def base_mode_at(self, t: float) -> int:
        """``base_mode`` as it was at monotonic time ``t``."""
        modes: list[tuple[float, int]] = self.__dict__["_modes"]
        mode = modes[0][1]
        for since, m in modes:
            if since > t:
                break
            mode = m
        return mode

    @property
    def cut(self) -> bool:
        return self.cut_after_sets is not None and len(self.sets_received) >= self.cut_after_sets

    def value_msg(self, name: str) -> ParamValue:
        names = list(self.params)
        p = self.params[name]
        return ParamValue(
            name, p.raw, p.param_type, len(names), names.index(name), self.system, self.component
        )

    def heartbeat(self, at: float | None = None) -> Heartbeat:
        """A HEARTBEAT (quadrotor, PX4) as sent at monotonic time ``at`` (default: now)."""
        mode = self.base_mode if at is None else self.base_mode_at(at)
        return Heartbeat(self.system, self.component, 2, 12, mode)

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
    """A :class:`Link` wired to a :class:`FakeVehicle`, with the real link's timing.

    Time is wall time (``time.monotonic``), as for :class:`~quadtune.mavlink.link.MavutilLink`:

    - the vehicle sends HEARTBEAT every ``heartbeat_period_s`` (PX4: 1 s), the first one
      ``first_heartbeat_s`` after the link opens, each with the vehicle's ``base_mode`` when it
      is sent; none while the vehicle is cut off;
    - a reply arrives ``latency_s`` after its request;
    - ``recv(timeout)`` returns the next message that has arrived, waiting (sleeping) up to
      ``timeout`` for one; ``recv(0.0)`` returns what has already arrived, or None at once.
    """

    def __init__(
        self,
        vehicle: FakeVehicle,
        heartbeat_period_s: float = 1.0,
        latency_s: float = 0.0005,
        first_heartbeat_s: float = 0.0,
    ) -> None:
        self.vehicle = vehicle
        self.sent: list[tuple[str, dict[str, object]]] = []
        self.heartbeat_period_s = heartbeat_period_s
        self.latency_s = latency_s
        self._inbox: list[tuple[float, int, Message]] = []  # (arrival time, order, message)
        self._order = 0
        self._next_heartbeat = time.monotonic() + first_heartbeat_s

    def _arrive(self, when: float, msg: Message) -> None:
        self._order += 1
        heapq.heappush(self._inbox, (when, self._order, msg))

    def deliver(self, msg: Message, delay_s: float = 0.0) -> None:
        """Make ``msg`` arrive ``delay_s`` from now (another sender, a stale or odd reply)."""
        self._arrive(time.monotonic() + delay_s, msg)

    def _heartbeats_until(self, now: float) -> None:
        """Send the heartbeats due by ``now`` (skipped, not queued, while the vehicle is cut)."""
        while self._next_heartbeat <= now:
            if not self.vehicle.cut:
                sent = self._next_heartbeat
                self._arrive(sent + self.latency_s, self.vehicle.heartbeat(at=sent))
            self._next_heartbeat += self.heartbeat_period_s

    def _do(self, kind: str, system: int, component: int, **kw: object) -> None:
        now = time.monotonic()
        self._heartbeats_until(now)
        self.sent.append((kind, dict(system=system, component=component, **kw)))
        replies = self.vehicle.lossy(self.vehicle.handle(kind, system, component, **kw))
        for m in replies:
            self._arrive(now + self.latency_s, m)

    def send_heartbeat(self) -> None:
        self.sent.append(("heartbeat", {}))

    def request_list(self, system: int, component: int) -> None:
        self._do("list", system, component)

    def request_read(self, system: int, component: int, name: str = "", index: int = -1) -> None:
        self._do("read", system, component, name=name, index=index)

    def send_set(self, system: int, component: int, name: str, raw: bytes, param_type: int) -> None:
        self._do("set", system, component, name=name, raw=raw, param_type=param_type)

    def recv(self, timeout_s: float) -> Message | None:
        deadline = time.monotonic() + max(0.0, timeout_s)
        while True:
            now = time.monotonic()
            self._heartbeats_until(now)
            if self._inbox and self._inbox[0][0] <= now:
                return heapq.heappop(self._inbox)[2]
            due = min(self._inbox[0][0] if self._inbox else math.inf, self._next_heartbeat)
            if due > deadline:
                time.sleep(max(0.0, deadline - now))
                return None
            time.sleep(max(0.0, due - now))

    def close(self) -> None:
        pass
