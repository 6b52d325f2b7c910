"""Seeded mutations of a ULog file: the damage real logs and careless or hostile users bring.

Each operator takes the bytes and a ``random.Random`` and returns new bytes; :func:`mutate`
picks one to three of them. Operators: byte flips (anywhere, or in the definitions), a cut,
a new header start timestamp (also >= 2**63), impossible field values, a mangled format
definition (array sizes, types), a dropped or doubled message, a message size field changed,
garbage inserted, nested-array and self-containing formats.
"""

from __future__ import annotations

import random
import struct

from helpers import ulog_bytes as ub

_VALUES = (float("nan"), float("inf"), -float("inf"), 1e30, -3e38, 0.0, 7.0, -1.0)
_TYPES = ("uint8_t", "int16_t", "float", "double", "uint64_t", "bool", "char", "vehicle_status")
_TOPICS = (
    ("vehicle_attitude", ("q[0]", "q[1]", "q[2]", "q[3]", "timestamp")),
    ("vehicle_local_position", ("x", "y", "z", "vx", "vz", "timestamp")),
    ("vehicle_thrust_setpoint", ("xyz[2]", "timestamp")),
    ("vehicle_torque_setpoint", ("xyz[0]", "xyz[1]")),
    ("vehicle_attitude_setpoint", ("q_d[0]", "thrust_body[2]")),
    ("vehicle_status", ("arming_state", "nav_state", "timestamp")),
    ("vehicle_land_detected", ("landed", "timestamp")),
    ("actuator_controls_0", ("control[0]", "control[3]", "timestamp")),
)


def _defs_end(data: bytes) -> int:
    try:
        return ub.first_offset(data, "A")
    except StopIteration:
        return len(data)


def flip(data: bytes, rng: random.Random) -> bytes:
    out = bytearray(data)
    for _ in range(rng.randint(1, 32)):
        out[rng.randrange(len(out))] = rng.randrange(256)
    return bytes(out)


def flip_definitions(data: bytes, rng: random.Random) -> bytes:
    out = bytearray(data)
    end = max(17, _defs_end(data))
    for _ in range(rng.randint(1, 8)):
        out[rng.randrange(16, end)] = rng.randrange(256)
    return bytes(out)


def cut(data: bytes, rng: random.Random) -> bytes:
    return data[: rng.randrange(0, len(data))]


def start_timestamp(data: bytes, rng: random.Random) -> bytes:
    choices = (2**63, 2**64 - 1, 2**63 + rng.randrange(2**62), 0, rng.randrange(2**64), 10**15)
    return ub.with_start_timestamp(data, rng.choice(choices))


def field_values(data: bytes, rng: random.Random) -> bytes:
    topic, fields = rng.choice(_TOPICS)
    field = rng.choice(fields)
    value: float | int
    if field == "timestamp":
        value = rng.choice((0, 2**63, 2**64 - 1, rng.randrange(2**64)))
    elif field in ("arming_state", "nav_state", "landed"):
        value = rng.randrange(256)
    else:
        value = rng.choice(_VALUES)
    try:
        return ub.set_field(data, topic, field, value, every=rng.choice((1, 2, 7, 50)))
    except (KeyError, struct.error, ValueError, UnicodeDecodeError):
        return data  # the topic or field is not in this log (or not a flat format)


def mangle_format(data: bytes, rng: random.Random) -> bytes:
    formats = [(off, p) for off, k, p in ub.messages(data) if k == "F"]
    if not formats:
        return data
    off, payload = rng.choice(formats)
    text = payload.decode(errors="replace")
    name, _, fields = text.partition(":")
    items = [f for f in fields.split(";") if f]
    if not items:
        return data
    i = rng.randrange(len(items))
    type_str, _, fname = items[i].partition(" ")
    base = type_str.split("[")[0]
    if rng.random() < 0.5:
        items[i] = f"{base}[{rng.choice((0, 1, 3, 255, 4097, 65535))}] {fname}"
    else:
        items[i] = f"{rng.choice(_TYPES)} {fname}"
    new = ub.message("F", f"{name}:{';'.join(items)};".encode())
    size = struct.unpack_from("<H", data, off)[0]
    return data[:off] + new + data[off + 3 + size :]


def drop_or_double(data: bytes, rng: random.Random) -> bytes:
    msgs = list(ub.messages(data))
    if not msgs:
        return data
    off, kind, payload = rng.choice(msgs)
    end = off + 3 + len(payload)
    if rng.random() < 0.5:
        return data[:off] + data[end:]
    return data[:end] + data[off:end] + data[end:]


def size_field(data: bytes, rng: random.Random) -> bytes:
    msgs = list(ub.messages(data))
    if not msgs:
        return data
    off = rng.choice(msgs)[0]
    return data[:off] + struct.pack("<H", rng.randrange(65536)) + data[off + 2 :]


def garbage(data: bytes, rng: random.Random) -> bytes:
    at = rng.randrange(16, max(17, len(data)))
    block = bytes(rng.randrange(256) for _ in range(rng.randint(1, 256)))
    return data[:at] + block + data[at:]


def format_bombs(data: bytes, rng: random.Random) -> bytes:
    try:
        if rng.random() < 0.5:
            return ub.self_containing(data)
        return ub.nested_array_bomb(data, levels=rng.randint(2, 5), size=rng.choice((300, 65535)))
    except StopIteration:
        return data


OPERATORS = (
    flip,
    flip_definitions,
    cut,
    start_timestamp,
    field_values,
    field_values,
    mangle_format,
    drop_or_double,
    size_field,
    garbage,
    format_bombs,
)


def mutate(data: bytes, rng: random.Random) -> tuple[bytes, list[str]]:
    """One to three operators applied in turn; returns the bytes and the operators' names."""
    names = []
    for _ in range(rng.choice((1, 1, 2, 3))):
        op = rng.choice(OPERATORS)
        data = op(data, rng)
        names.append(op.__name__)
    return data, names
