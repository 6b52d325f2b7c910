"""ULog files as bytes: walk the messages, patch the header, insert messages (damaged logs)."""

from __future__ import annotations

import struct
from collections.abc import Iterator

HEADER_BYTES = 16


def messages(data: bytes) -> Iterator[tuple[int, str, bytes]]:
    """(offset, type, payload) of each complete message after the 16-byte header."""
    pos = HEADER_BYTES
    while pos + 3 <= len(data):
        size, kind = struct.unpack_from("<HB", data, pos)
        if pos + 3 + size > len(data):
            return
        yield pos, chr(kind), data[pos + 3 : pos + 3 + size]
        pos += 3 + size


def message(kind: str, payload: bytes) -> bytes:
    """One framed message."""
    return struct.pack("<HB", len(payload), ord(kind)) + payload


def with_start_timestamp(data: bytes, start_us: int) -> bytes:
    """The log with the header's start timestamp replaced (uint64)."""
    return data[:8] + struct.pack("<Q", start_us % (1 << 64)) + data[16:]


def first_offset(data: bytes, kind: str) -> int:
    """Offset of the first message of ``kind``."""
    return next(off for off, k, _ in messages(data) if k == kind)


def insert_before(data: bytes, kind: str, extra: bytes) -> bytes:
    """``extra`` (framed messages) inserted before the first message of ``kind``."""
    at = first_offset(data, kind)
    return data[:at] + extra + data[at:]


def nested_array_bomb(data: bytes, levels: int = 4, size: int = 65535) -> bytes:
    """Formats n0..n<levels> each an array of the one below, and a topic subscribed to the top.

    pyulog would flatten it to ``size ** levels`` fields before reading a sample.
    """
    defs = message("F", f"n0:uint8_t[{size}] a;".encode())
    for i in range(1, levels):
        defs += message("F", f"n{i}:n{i - 1}[{size}] a;".encode())
    top = f"n{levels - 1}"
    defs += message("F", f"bomb:uint64_t timestamp;{top}[{size}] b;".encode())
    data = insert_before(data, "A", defs)
    return insert_before(data, "A", message("A", struct.pack("<BH", 0, 999) + b"bomb"))


def self_containing(data: bytes) -> bytes:
    """A format that contains itself, and a topic subscribed to it."""
    defs = message("F", b"loop:uint64_t timestamp;loop inner;")
    data = insert_before(data, "A", defs)
    return insert_before(data, "A", message("A", struct.pack("<BH", 0, 998) + b"loop"))


_SIZES = {
    "int8_t": ("b", 1),
    "uint8_t": ("B", 1),
    "bool": ("?", 1),
    "char": ("c", 1),
    "int16_t": ("h", 2),
    "uint16_t": ("H", 2),
    "int32_t": ("i", 4),
    "uint32_t": ("I", 4),
    "int64_t": ("q", 8),
    "uint64_t": ("Q", 8),
    "float": ("f", 4),
    "double": ("d", 8),
}


def _field_offset(fmt: bytes, field: str) -> tuple[int, str]:
    """Byte offset in a sample and struct code of a flat field such as ``q[2]`` or ``x``."""
    name, _, rest = field.partition("[")
    index = int(rest.rstrip("]")) if rest else 0
    off = 0
    for item in fmt.decode().split(":", 1)[1].split(";"):
        if not item:
            continue
        type_str, fname = item.split(" ")
        base, _, count = type_str.partition("[")
        code, size = _SIZES[base]
        if fname == name:
            return off + index * size, code
        off += size * (int(count.rstrip("]")) if count else 1)
    raise KeyError(field)


def set_field(data: bytes, topic: str, field: str, value: float, every: int = 1) -> bytes:
    """Every ``every``-th sample of ``topic`` with ``field`` set to ``value`` (flat formats)."""
    formats = {p.split(b":", 1)[0].decode(): p for _, k, p in messages(data) if k == "F"}
    off, code = _field_offset(formats[topic], field)
    ids = {
        struct.unpack_from("<H", p, 1)[0]
        for _, k, p in messages(data)
        if k == "A" and p[3:].decode(errors="replace") == topic
    }
    out = bytearray(data)
    n = 0
    for pos, k, p in messages(data):
        if k == "D" and struct.unpack_from("<H", p, 0)[0] in ids:
            if n % every == 0:
                struct.pack_into("<" + code, out, pos + 3 + 2 + off, value)
            n += 1
    return bytes(out)
