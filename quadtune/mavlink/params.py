"""The MAVLink parameter protocol over a :class:`~quadtune.mavlink.link.Link`.

- :func:`wait_heartbeat` picks the autopilot's system and component IDs.
- :func:`fetch_named` reads the given names with PARAM_REQUEST_READ (a few round trips, whatever
  the size of the vehicle's list).
- :func:`fetch_all` reads the full list, skips PX4's ``_HASH_CHECK``, tolerates duplicates and
  out-of-order replies, and re-requests missing indices by index.
- :func:`fresh_heartbeat` waits for a HEARTBEAT sent after a given moment (the armed check).
- :func:`set_param` sends PARAM_SET and accepts only a PARAM_VALUE with the same name *and* the
  same wire bytes as confirmation, retrying until a deadline.

Values are encoded as PX4 expects: REAL32 as an IEEE float32, every integer type bytewise in the
4-byte field (:func:`encode`, :func:`decode`).
"""

from __future__ import annotations

import math
import re
import struct
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from quadtune.core.errors import ConfigError, LinkError, LinkTimeout
from quadtune.mavlink.link import MAV_TYPE_GCS, Heartbeat, Link, ParamValue

UINT8, INT8, UINT16, INT16, UINT32, INT32, REAL32 = 1, 2, 3, 4, 5, 6, 9
TYPE_NAMES = {
    UINT8: "UINT8",
    INT8: "INT8",
    UINT16: "UINT16",
    INT16: "INT16",
    UINT32: "UINT32",
    INT32: "INT32",
    REAL32: "REAL32",
}
TYPE_BY_NAME = {v: k for k, v in TYPE_NAMES.items()}
_INT_FORMATS = {UINT8: "<B", INT8: "<b", UINT16: "<H", INT16: "<h", UINT32: "<I", INT32: "<i"}
HASH_CHECK = "_HASH_CHECK"
NAME_MAX = 16  # param_id is char[16], not NUL-terminated when full

Value = int | float
FLOAT32_MAX = 3.4028234663852886e38
_NAME = re.compile(r"[\x21-\x7e]{1,16}")  # printable ASCII, no blanks: what a .params line holds


def name_problem(name: object) -> str | None:
    """Why ``name`` cannot be a parameter name (1..16 printable ASCII, no blanks), or None."""
    if isinstance(name, str) and _NAME.fullmatch(name):
        return None
    shown = repr(name)[:40]
    if isinstance(name, str) and not 0 < len(name) <= NAME_MAX:
        return f"{shown} has {len(name)} characters, expected 1..{NAME_MAX}"
    return f"expected printable ASCII without blanks (no tab, newline or NUL), found {shown}"


def value_problem(value: object, param_type: int) -> str | None:
    """Why ``value`` cannot be stored as ``param_type``, or None (finite float32, integer fit)."""
    if param_type not in TYPE_NAMES:
        return f"expected a MAV_PARAM_TYPE in {sorted(TYPE_NAMES)}, found {param_type!r}"
    if isinstance(value, bool) or not isinstance(value, int | float):
        return f"expected a number, found {value!r}"[:120]
    if param_type == REAL32:
        try:
            fits = math.isfinite(value) and math.isfinite(decode(encode(value, REAL32), REAL32))
        except (ConfigError, OverflowError):
            fits = False
        if not fits:
            return f"expected a finite REAL32 (|x| <= {FLOAT32_MAX:.8g}), found {_short(value)}"
        return None
    if isinstance(value, float) and not value.is_integer():
        return f"expected an integer for {TYPE_NAMES[param_type]}, found {value!r}"
    try:
        struct.pack(_INT_FORMATS[param_type], int(value))
    except (struct.error, OverflowError):
        bits = struct.calcsize(_INT_FORMATS[param_type]) * 8
        return f"{_short(value)} does not fit in {TYPE_NAMES[param_type]} ({bits} bits)"
    return None


def _short(value: Value) -> str:
    if isinstance(value, float):
        return f"{value:.7g}"
    return str(value) if abs(value) < 10**30 else f"an integer of {value.bit_length()} bits"


def encode(value: Value, param_type: int) -> bytes:
    """4 wire bytes for ``value``: float32 for REAL32, little-endian bytewise for integer types."""
    if param_type == REAL32:
        try:
            return struct.pack("<f", float(value))
        except OverflowError:
            raise ConfigError(f"{value!r} does not fit in a float32") from None
    fmt = _INT_FORMATS.get(param_type)
    if fmt is None:
        raise ConfigError(f"unsupported MAV_PARAM_TYPE {param_type}")
    if isinstance(value, float) and not value.is_integer():
        raise ConfigError(f"expected an integer for {TYPE_NAMES[param_type]}, found {value!r}")
    try:
        return (struct.pack(fmt, int(value)) + b"\0\0\0\0")[:4]
    except struct.error:
        raise ConfigError(f"{value!r} does not fit in {TYPE_NAMES[param_type]}") from None


def decode(raw: bytes, param_type: int) -> Value:
    """The value in 4 wire bytes: a float for REAL32, an int for integer types."""
    if param_type == REAL32:
        return struct.unpack("<f", raw)[0]
    fmt = _INT_FORMATS.get(param_type)
    if fmt is None:
        raise LinkError(f"unsupported MAV_PARAM_TYPE {param_type} on the wire")
    return struct.unpack(fmt, raw[: struct.calcsize(fmt)])[0]


def same_value(a: Value, b: Value, param_type: int) -> bool:
    """Equal after rounding both to the parameter's wire type (float32-aware; NaN != NaN)."""
    if param_type == REAL32:
        fa, fb = decode(encode(a, REAL32), REAL32), decode(encode(b, REAL32), REAL32)
        return fa == fb  # 0.0 == -0.0 is fine for a gain; NaN is never "unchanged"
    return int(a) == int(b)


def float32_repr(value: Value, param_type: int) -> Value:
    """The value as the vehicle stores it (float32-rounded, shortest decimal that round-trips)."""
    if param_type != REAL32:
        return int(value)
    f = decode(encode(value, REAL32), REAL32)
    if not math.isfinite(f):
        return f
    for digits in range(6, 10):
        s = float(f"{f:.{digits}g}")
        if decode(encode(s, REAL32), REAL32) == f:
            return s
    return f


@dataclass(frozen=True)
class Target:
    """The autopilot's MAVLink address."""

    system: int
    component: int


@dataclass
class Session:
    """A link with its target, the latest vehicle heartbeat and the timing the retries use.

    ``timeout_s`` bounds each operation (one write, one read, the list); ``retry_s`` is the
    interval between re-sends, adapted to the measured round trip unless ``retry_fixed``.
    """

    link: Link
    target: Target
    heartbeat: Heartbeat
    timeout_s: float = 5.0
    retry_s: float = 0.1
    retry_fixed: bool = False
    rtt_s: list[float] = field(default_factory=list)
    stats: dict[str, int] = field(default_factory=lambda: {"sent": 0, "resent": 0, "ignored": 0})
    _last_ping: float = field(default_factory=time.monotonic, repr=False)

    def note_rtt(self, rtt: float) -> None:
        """Record a round trip; retry at 4× the slowest recent one, within [20 ms, 1 s]."""
        self.rtt_s.append(rtt)
        if not self.retry_fixed:
            self.retry_s = min(1.0, max(0.02, 4.0 * max(self.rtt_s[-8:])))

    def ping(self) -> None:
        """Send our own 1 Hz ground-station heartbeat, as a GCS should while it talks."""
        if time.monotonic() - self._last_ping >= 1.0:
            self.link.send_heartbeat()
            self._last_ping = time.monotonic()

    def take(self, msg: Heartbeat | ParamValue) -> ParamValue | None:
        """Note a target heartbeat (:attr:`heartbeat`); the message if it is the target's value."""
        mine = (msg.system, msg.component) == (self.target.system, self.target.component)
        if isinstance(msg, Heartbeat):
            if mine:
                self.heartbeat = msg
            return None
        if mine:
            return msg
        self.stats["ignored"] += 1
        return None

    def recv(self, timeout_s: float) -> ParamValue | None:
        """Next PARAM_VALUE from the target; heartbeats update :attr:`heartbeat` on the way."""
        deadline = time.monotonic() + timeout_s
        self.ping()
        while True:
            msg = self.link.recv(max(0.0, deadline - time.monotonic()))
            if msg is None:
                return None
            pv = self.take(msg)
            if pv is not None:
                return pv


def wait_heartbeat(
    link: Link, timeout_s: float, where: str = "the link", component: int | None = None
) -> Heartbeat:
    """The first autopilot HEARTBEAT (GCS heartbeats are skipped); raise LinkTimeout without one.

    With ``component``, the first non-GCS heartbeat from that component id instead (e.g. 191,
    the companion computer ``quadtune fly`` runs as).
    """
    deadline = time.monotonic() + timeout_s
    next_ping = 0.0
    while (left := deadline - time.monotonic()) > 0:
        now = time.monotonic()
        if now >= next_ping:  # udpout peers only learn our address from what we send
            link.send_heartbeat()
            next_ping = now + 0.5
        msg = link.recv(min(left, 0.1))
        if not isinstance(msg, Heartbeat):
            continue
        if component is None and msg.is_vehicle:
            return msg
        if component is not None and msg.component == component and msg.mav_type != MAV_TYPE_GCS:
            return msg
    what = "vehicle HEARTBEAT" if component is None else f"HEARTBEAT from component {component}"
    raise LinkTimeout(f"{where}: no {what} within {timeout_s:g} s")


def connect(
    link: Link, timeout_s: float = 5.0, where: str = "the link", component: int | None = None
) -> Session:
    """Wait for the autopilot's (or ``component``'s) heartbeat; a session aimed at it."""
    hb = wait_heartbeat(link, timeout_s, where, component)
    return Session(link, Target(hb.system, hb.component), hb, timeout_s=timeout_s)


DRAIN_MAX = 4096  # messages read without waiting before the fresh-heartbeat wait begins


def fresh_heartbeat(s: Session, timeout_s: float) -> Heartbeat:
    """The target's state as of now: a HEARTBEAT it sent after this call began.

    First reads what is already queued (PX4 keeps sending while a prompt waits); a queued
    heartbeat that says *armed* is returned at once. Then waits for the next heartbeat to
    arrive, which was sent after the queue was empty. Raises LinkTimeout without one.
    """
    for _ in range(DRAIN_MAX):
        msg = s.link.recv(0.0)
        if msg is None:
            break
        s.take(msg)
        if isinstance(msg, Heartbeat) and msg is s.heartbeat and msg.armed:
            return msg
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        s.ping()
        msg = s.link.recv(min(left, 0.25))
        if msg is not None:
            s.take(msg)
            if isinstance(msg, Heartbeat) and msg is s.heartbeat:
                return msg
    raise LinkTimeout(f"no HEARTBEAT from system {s.target.system} within {timeout_s:g} s")


def fetch_named(s: Session, names: Sequence[str], quiet_rounds: int = 4) -> dict[str, ParamValue]:
    """The target's values of ``names`` (those it has), by PARAM_REQUEST_READ by name.

    Every name is requested at once; the unanswered ones are re-requested each retry interval.
    A vehicle does not answer for a name it lacks, so after ``quiet_rounds`` intervals without
    a new answer the full list (:func:`fetch_all`) decides what exists. Raises LinkTimeout
    after ``s.timeout_s`` without progress.
    """
    want = list(dict.fromkeys(names))
    got: dict[str, ParamValue] = {}
    t0 = sent_at = last_progress = time.monotonic()
    resent0, quiet = s.stats["resent"], 0
    _request_names(s, want)
    while len(got) < len(want):
        msg = s.recv(max(0.0, sent_at + s.retry_s - time.monotonic()))
        now = time.monotonic()
        if msg is not None:
            if msg.name in want and msg.name not in got:
                if not got and s.stats["resent"] == resent0:  # Karn: never time a re-send
                    s.note_rtt(now - t0)
                got[msg.name] = msg
                last_progress, quiet = now, 0
            if now < sent_at + s.retry_s:
                continue
        if now - last_progress > s.timeout_s:
            raise LinkTimeout(
                f"read {len(want)} parameter(s) from system {s.target.system}: "
                f"got {len(got)} within {s.timeout_s:g} s"
            )
        quiet += now - last_progress >= s.retry_s
        if quiet >= quiet_rounds:
            full = fetch_all(s)
            return {n: full[n] for n in want if n in full}
        _request_names(s, [n for n in want if n not in got][:64])
        s.stats["resent"] += 1
        sent_at = time.monotonic()
    return got


def _request_names(s: Session, names: Sequence[str]) -> None:
    for name in names:
        s.link.request_read(s.target.system, s.target.component, name=name)
    s.stats["sent"] += len(names)


def fetch_all(s: Session) -> dict[str, ParamValue]:
    """Every parameter of the target, by name (``_HASH_CHECK`` excluded).

    Sends PARAM_REQUEST_LIST, then PARAM_REQUEST_READ by index for whatever is still missing
    once replies pause for one retry interval. Raises LinkTimeout after ``s.timeout_s`` without
    progress.
    """
    t0 = time.monotonic()
    resent0 = s.stats["resent"]
    s.link.request_list(s.target.system, s.target.component)
    s.stats["sent"] += 1
    by_index: dict[int, ParamValue] = {}
    count: int | None = None
    last_progress = t0
    stalls_left = max_stalls = max(3, math.ceil(s.timeout_s / s.retry_s))
    first = True
    while count is None or len(by_index) < count:
        msg = s.recv(s.retry_s)
        now = time.monotonic()
        if msg is not None:
            if first and s.stats["resent"] == resent0:  # Karn: never time a re-sent request
                s.note_rtt(now - t0)
            first = False
            if msg.name == HASH_CHECK or msg.index < 0 or msg.index >= 65535:
                continue
            count = msg.count if count is None else count
            if msg.count != count:  # the list changed under us: start over
                by_index.clear()
                count = msg.count
            if msg.index not in by_index:
                last_progress, stalls_left = now, max_stalls
            by_index[msg.index] = msg
            continue
        stalls_left -= 1
        if now - last_progress > s.timeout_s or stalls_left <= 0:
            got = f"{len(by_index)} of {count}" if count is not None else "none"
            raise LinkTimeout(
                f"parameter list from system {s.target.system}: got {got} within {s.timeout_s:g} s"
            )
        if count is None:
            s.link.request_list(s.target.system, s.target.component)
        else:
            missing = [i for i in range(count) if i not in by_index]
            for i in missing[:64]:  # a bounded burst per round; PX4 has ~1000 parameters
                s.link.request_read(s.target.system, s.target.component, index=i)
        s.stats["resent"] += 1
    return {m.name: m for m in by_index.values()}


def _await(
    s: Session, send: Callable[[], None], accept: Callable[[ParamValue], bool], what: str
) -> ParamValue:
    """Send, then re-send every retry interval until ``accept`` takes a reply.

    Gives up with LinkTimeout after ``s.timeout_s`` of wall time or as many attempts as fit in
    it, whichever comes first (a link that answers "nothing" instantly still ends).
    """
    t0 = time.monotonic()
    deadline = t0 + s.timeout_s
    attempts_left = max(3, math.ceil(s.timeout_s / s.retry_s))
    sent_at = t0
    send()
    s.stats["sent"] += 1
    while True:
        msg = s.recv(max(0.0, min(sent_at + s.retry_s, deadline) - time.monotonic()))
        now = time.monotonic()
        if msg is not None:
            if accept(msg):
                if sent_at == t0:  # Karn: a reply after a re-send may answer either one
                    s.note_rtt(now - sent_at)
                return msg
            s.stats["ignored"] += 1
            if now < min(sent_at + s.retry_s, deadline):
                continue
        attempts_left -= 1
        if now >= deadline or attempts_left <= 0:
            raise LinkTimeout(f"{what}: no matching PARAM_VALUE within {s.timeout_s:g} s")
        sent_at = time.monotonic()
        send()
        s.stats["resent"] += 1


def read_param(s: Session, name: str) -> ParamValue:
    """PARAM_REQUEST_READ by name, with retries."""
    return _await(
        s,
        lambda: s.link.request_read(s.target.system, s.target.component, name=name),
        lambda m: m.name == name,
        f"read {name}",
    )


def set_param(s: Session, name: str, value: Value, param_type: int) -> ParamValue:
    """PARAM_SET ``name`` and wait for a PARAM_VALUE echoing the same name and wire bytes."""
    raw = encode(value, param_type)
    return _await(
        s,
        lambda: s.link.send_set(s.target.system, s.target.component, name, raw, param_type),
        lambda m: m.name == name and m.raw == raw,
        f"write {name}={value!r}",
    )
