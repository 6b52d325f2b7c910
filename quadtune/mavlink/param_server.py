"""A MAVLink parameter *server* for one component, as PX4 serves its parameters.

:class:`ParamServer` is pure protocol logic: it takes decoded requests (:class:`ListRequest`,
:class:`ReadRequest`, :class:`SetRequest`) and returns the PARAM_VALUE messages
(:class:`~quadtune.mavlink.link.ParamValue`) to send, so it is testable without sockets. The
behaviour follows PX4's mavlink module:

- PARAM_REQUEST_LIST: ``_HASH_CHECK`` first (index 65535, an INT32 hash of names, types and
  values), then every parameter in index order, paced at ``rate_hz`` (PX4: about 1,000/s).
  Paced output comes from :meth:`ParamServer.due`; a new list request restarts the stream.
- PARAM_REQUEST_READ: by index when ``index >= 0``, else by name; unknown ones get no answer.
- PARAM_SET: the 4 wire bytes are decoded with the parameter's stored type (INT32 bytewise in
  the float field, as PX4 sends it), checked by the ``validate`` hook, stored, and echoed with
  PARAM_VALUE. A refused set is answered with the current value, so a client sees it did not
  take. Unknown names get no answer (PX4 only logs them).
- Requests for another system, or for another component (``target_component`` 0 = all), are
  ignored.

:class:`MavlinkParamPort` is the thin pymavlink adapter: it decodes pymavlink messages into
requests and sends the replies with their raw bytes intact.
"""

from __future__ import annotations

import math
import struct
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from quadtune.core.errors import ConfigError
from quadtune.mavlink.link import ParamValue
from quadtune.mavlink.params import HASH_CHECK, INT32, NAME_MAX, REAL32, Value, decode, encode

HASH_INDEX = 65535  # PX4 sends _HASH_CHECK with param_index -1 as a uint16
MAV_COMP_ID_ALL = 0

#: ``validate(name, new_value, old_value)`` returns a reason to refuse, or None to accept.
Validator = Callable[[str, Value, Value], "str | None"]
#: ``on_change(name, old_value, new_value)`` runs after an accepted PARAM_SET is stored.
OnChange = Callable[[str, Value, Value], None]


@dataclass(frozen=True)
class ListRequest:
    """PARAM_REQUEST_LIST for (``target_system``, ``target_component``)."""

    target_system: int
    target_component: int


@dataclass(frozen=True)
class ReadRequest:
    """PARAM_REQUEST_READ: by ``index`` when it is >= 0, else by ``name``."""

    target_system: int
    target_component: int
    name: str = ""
    index: int = -1


@dataclass(frozen=True)
class SetRequest:
    """PARAM_SET: ``raw`` is the 4-byte param_value field exactly as received."""

    target_system: int
    target_component: int
    name: str
    raw: bytes
    param_type: int


Request = ListRequest | ReadRequest | SetRequest


@dataclass(frozen=True)
class Refusal:
    """A PARAM_SET that was answered with the old value: what, when (server time, s) and why."""

    name: str
    value: Value
    reason: str
    t_s: float


def range_validator(ranges: Mapping[str, tuple[float | None, float | None]]) -> Validator:
    """A validator refusing values outside ``ranges[name] = (lo, hi)`` (None: unbounded)."""

    def check(name: str, new: Value, old: Value) -> str | None:
        lo, hi = ranges.get(name, (None, None))
        if isinstance(new, float) and not math.isfinite(new):
            return f"{name}: {new!r} is not finite"
        if lo is not None and new < lo:
            return f"{name}: {new!r} below the minimum {lo!r}"
        if hi is not None and new > hi:
            return f"{name}: {new!r} above the maximum {hi!r}"
        return None

    return check


class ParamServer:
    """The parameters of one MAVLink component (``system``, ``component``) and their protocol.

    ``table`` maps name -> (MAV_PARAM_TYPE, value); its order gives the indices. Times passed
    to :meth:`handle` and :meth:`due` are any monotonic clock in seconds.
    """

    def __init__(
        self,
        table: Mapping[str, tuple[int, Value]],
        system: int = 1,
        component: int = 1,
        rate_hz: float = 1000.0,
        validate: Validator | None = None,
        on_change: OnChange | None = None,
        hash_check: bool = True,
    ) -> None:
        if rate_hz <= 0:
            raise ConfigError(f"parameter list rate must be > 0 /s, found {rate_hz!r}")
        self.system, self.component = system, component
        self.rate_hz = rate_hz
        self.validate, self.on_change, self.hash_check = validate, on_change, hash_check
        self._names: list[str] = []
        self._raw: dict[str, bytes] = {}
        self._type: dict[str, int] = {}
        for name, (ptype, value) in table.items():
            if not name.isascii() or not 0 < len(name) <= NAME_MAX:
                raise ConfigError(f"parameter name {name!r}: expected 1..{NAME_MAX} ASCII")
            self._names.append(name)
            self._type[name] = ptype
            self._raw[name] = encode(value, ptype)
        self._index = {n: i for i, n in enumerate(self._names)}
        self._list_t0: float | None = None
        self._list_sent = 0  # messages of the current list stream already returned
        self.refusals: list[Refusal] = []

    # --- the table ---------------------------------------------------------------------------

    @property
    def names(self) -> list[str]:
        return list(self._names)

    def __contains__(self, name: object) -> bool:
        return name in self._raw

    def get(self, name: str) -> Value:
        """The stored value (a float for REAL32, an int otherwise); KeyError if unknown."""
        return decode(self._raw[name], self._type[name])

    def param_type(self, name: str) -> int:
        return self._type[name]

    def values(self) -> dict[str, Value]:
        return {n: self.get(n) for n in self._names}

    def set_local(self, name: str, value: Value) -> ParamValue:
        """Change a value from the owner's side (no validation); the PARAM_VALUE to broadcast."""
        self._raw[name] = encode(value, self._type[name])
        return self.value_msg(name)

    def value_msg(self, name: str) -> ParamValue:
        return ParamValue(
            name,
            self._raw[name],
            self._type[name],
            len(self._names),
            self._index[name],
            self.system,
            self.component,
        )

    def hash_msg(self) -> ParamValue:
        """``_HASH_CHECK``: a CRC32 over names, types and values, as an INT32 at index 65535."""
        crc = 0
        for n in self._names:
            crc = zlib.crc32(n.encode() + bytes([self._type[n]]) + self._raw[n], crc)
        raw = struct.pack("<I", crc)
        return ParamValue(
            HASH_CHECK, raw, INT32, len(self._names), HASH_INDEX, self.system, self.component
        )

    # --- the protocol ------------------------------------------------------------------------

    def handle(self, req: Request, now_s: float) -> list[ParamValue]:
        """The immediate replies to ``req`` (a list request only starts the paced stream)."""
        if req.target_system != self.system or req.target_component not in (
            self.component,
            MAV_COMP_ID_ALL,
        ):
            return []
        if isinstance(req, ListRequest):
            self._list_t0, self._list_sent = now_s, 0
            return []
        if isinstance(req, ReadRequest):
            return self._read(req)
        return self._set(req, now_s)

    def _read(self, req: ReadRequest) -> list[ParamValue]:
        if req.index >= 0:
            if req.index < len(self._names):
                return [self.value_msg(self._names[req.index])]
            return []
        return [self.value_msg(req.name)] if req.name in self._raw else []

    def _set(self, req: SetRequest, now_s: float) -> list[ParamValue]:
        name = req.name
        if name not in self._raw:
            return []
        old = self.get(name)
        reason = None
        if req.param_type != self._type[name]:
            reason = f"{name}: type {req.param_type} sent, the parameter is type {self._type[name]}"
            new: Value = old
        else:
            new = decode(req.raw, self._type[name])
            if self._type[name] == REAL32 and not math.isfinite(new):
                reason = f"{name}: {new!r} is not finite"
            elif self.validate is not None:
                reason = self.validate(name, new, old)
        if reason is not None:
            self.refusals.append(Refusal(name, new, reason, now_s))
            return [self.value_msg(name)]
        self._raw[name] = bytes(req.raw[:4])
        if self.on_change is not None:
            self.on_change(name, old, new)
        return [self.value_msg(name)]

    def due(self, now_s: float, max_burst: int = 256) -> list[ParamValue]:
        """The list-stream messages due by ``now_s`` at ``rate_hz`` (at most ``max_burst``)."""
        if self._list_t0 is None:
            return []
        total = len(self._names) + (1 if self.hash_check else 0)
        allowed = min(total, 1 + int((now_s - self._list_t0) * self.rate_hz))
        out: list[ParamValue] = []
        while self._list_sent < allowed and len(out) < max_burst:
            i = self._list_sent - (1 if self.hash_check else 0)
            out.append(self.hash_msg() if i < 0 else self.value_msg(self._names[i]))
            self._list_sent += 1
        if self._list_sent >= total:
            self._list_t0 = None
        return out

    @property
    def listing(self) -> bool:
        """True while a list stream is in progress."""
        return self._list_t0 is not None


# --- pymavlink adapter ---------------------------------------------------------------------------


def _frame_field0(frame: bytes) -> bytes:
    """The first 4 payload bytes of a MAVLink 1/2 frame (MAVLink 2 strips trailing zeros)."""
    start = 10 if frame[:1] == b"\xfd" else 6
    plen = frame[1]
    return (frame[start : start + min(plen, 4)] + b"\0\0\0\0")[:4]


def decode_request(msg: Any) -> Request | None:
    """The request in a pymavlink message, or None if it is not a parameter request."""
    kind = msg.get_type()
    if kind == "PARAM_REQUEST_LIST":
        return ListRequest(msg.target_system, msg.target_component)
    if kind == "PARAM_REQUEST_READ":
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
        return ReadRequest(msg.target_system, msg.target_component, name, msg.param_index)
    if kind == "PARAM_SET":
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
        raw = _frame_field0(bytes(msg.get_msgbuf()))
        return SetRequest(msg.target_system, msg.target_component, name, raw, msg.param_type)
    return None


def param_value_message(pv: ParamValue) -> Any:
    """A pymavlink PARAM_VALUE carrying ``pv.raw`` unchanged (no float round trip)."""
    from pymavlink.dialects.v20 import common

    msg = common.MAVLink_param_value_message(
        pv.name.encode(), 0.0, pv.param_type, pv.count, pv.index
    )
    payload = pv.raw + struct.pack("<HH16sB", pv.count, pv.index, pv.name.encode(), pv.param_type)
    msg.pack = lambda mav, force_mavlink1=False: msg._pack(
        mav, msg.crc_extra, payload, force_mavlink1=force_mavlink1
    )
    return msg


class MavlinkParamPort:
    """Serves ``server`` on a pymavlink connection's ``mav`` (its source IDs must match).

    Call :meth:`on_message` with every received message and :meth:`pump` regularly (every
    few milliseconds while :attr:`ParamServer.listing`); both send what is due.
    """

    def __init__(self, server: ParamServer, mav: Any, clock: Callable[[], float]) -> None:
        self.server, self.mav, self.clock = server, mav, clock

    def on_message(self, msg: Any) -> bool:
        """Handle ``msg`` if it is a parameter request; True if it was one."""
        req = decode_request(msg)
        if req is None:
            return False
        self.send(self.server.handle(req, self.clock()))
        self.pump()
        return True

    def pump(self) -> None:
        self.send(self.server.due(self.clock()))

    def send(self, values: list[ParamValue]) -> None:
        for pv in values:
            self.mav.send(param_value_message(pv))
