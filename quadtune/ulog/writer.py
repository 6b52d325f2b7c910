"""A small, fast ULog writer built from the public ULog format specification.

Layout written (all little-endian)::

    header   "ULog" 0x01 0x12 0x35, version 1, uint64 start timestamp [us]
    'B'      flag bits (no compat/incompat flags, no appended data)
    'F'      one format per topic name: "name:type field;type field;..."
    'I'      info messages (strings, ints, floats)
    'P'      initial parameters (int32_t or float)
    'A'      one subscription per (topic, multi_id)
    'D'/'L'  data and logged text, merged into one stream ordered by timestamp

Each topic's 'D' messages are built as one packed numpy structured array and the topics are
merged with a stable argsort on the timestamps, so no sample is packed in a Python loop. The
file is written to a temporary file beside the target and moved into place with ``os.replace``.
"""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadtune.core.errors import LogError
from quadtune.fileio import atomic_open

__all__ = ["TopicData", "write_ulog", "ULOG_TYPES", "flat_names"]

_MAGIC = b"ULog\x01\x12\x35"
#: The first timestamp (us) of the logs quadtune writes (simulate, fly): a log time t_s is
#: ``START_US + round(t_s * 1e6)``.
START_US = 1_000_000
_FILE_VERSION = 1

#: ULog scalar type -> numpy little-endian dtype string.
ULOG_TYPES: dict[str, str] = {
    "int8_t": "i1",
    "uint8_t": "u1",
    "int16_t": "<i2",
    "uint16_t": "<u2",
    "int32_t": "<i4",
    "uint32_t": "<u4",
    "int64_t": "<i8",
    "uint64_t": "<u8",
    "float": "<f4",
    "double": "<f8",
    "bool": "u1",
}

_TYPE_RE = re.compile(r"^([a-z0-9_]+)(?:\[(\d+)\])?$")
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_CHUNK_RECORDS = 1 << 16
_FLOAT32_MAX = float(np.finfo(np.float32).max)


@dataclass(frozen=True)
class TopicData:
    """One logged topic instance.

    ``fields`` are ``(ULog type, field name)`` pairs in message order, the first being
    ``("uint64_t", "timestamp")``; ``columns`` holds one array per flattened scalar, named as
    pyulog names them (``"q[0]"`` .. ``"q[3]"`` for ``("float[4]", "q")``).
    """

    name: str
    fields: tuple[tuple[str, str], ...]
    columns: Mapping[str, np.ndarray]
    multi_id: int = 0


def _parse_type(ulog_type: str) -> tuple[str, int | None]:
    """Split ``"float[4]"`` into ``("float", 4)``; scalars give ``(type, None)``."""
    m = _TYPE_RE.match(ulog_type)
    if m is None or m.group(1) not in ULOG_TYPES:
        raise LogError(
            f"unsupported ULog field type {ulog_type!r}; expected one of {sorted(ULOG_TYPES)}"
            " optionally with [N]"
        )
    return m.group(1), (int(m.group(2)) if m.group(2) else None)


def flat_names(fields: Sequence[tuple[str, str]]) -> list[tuple[str, str]]:
    """Flattened ``(column name, ULog base type)`` pairs, in message order."""
    out: list[tuple[str, str]] = []
    for ulog_type, name in fields:
        base, count = _parse_type(ulog_type)
        if count is None:
            out.append((name, base))
        else:
            out.extend((f"{name}[{i}]", base) for i in range(count))
    return out


def _check_int_range(topic: str, col: str, base: str, values: np.ndarray) -> None:
    """Reject integer columns whose values do not fit the ULog type (no silent wrap)."""
    if base in ("float", "double", "bool") or values.size == 0:
        return
    info = np.iinfo(np.dtype(ULOG_TYPES[base]))
    if values.dtype.kind == "f" and (
        not np.all(np.isfinite(values)) or np.any(values != np.round(values))
    ):
        raise LogError(f"topic {topic!r}, column {col!r}: expected integers of type {base}")
    lo, hi = values.min(), values.max()
    if lo < info.min or hi > info.max:
        raise LogError(
            f"topic {topic!r}, column {col!r}: values {lo}..{hi} do not fit {base}"
            f" ({info.min}..{info.max})"
        )


def _check_float32(topic: str, col: str, values: np.ndarray) -> None:
    """Reject finite values that float32 would turn into infinity (NaN and inf pass as is)."""
    if values.size == 0 or values.dtype.kind not in "fiu":
        return
    finite = values[np.isfinite(values)] if values.dtype.kind == "f" else values
    if finite.size and float(np.max(np.abs(finite))) > _FLOAT32_MAX:
        raise LogError(
            f"topic {topic!r}, column {col!r}: a value of {float(np.max(np.abs(finite))):g}"
            " does not fit float32 (|x| <= 3.4e38)"
        )


def _records(topic: TopicData, msg_id: int) -> tuple[np.ndarray, np.ndarray]:
    """The topic's 'D' messages as an (n, size) uint8 array, and its timestamps [us]."""
    if not topic.fields or topic.fields[0] != ("uint64_t", "timestamp"):
        raise LogError(
            f"topic {topic.name!r}: the first field must be ('uint64_t', 'timestamp'),"
            f" got {topic.fields[:1]}"
        )
    flat = flat_names(topic.fields)
    missing = [c for c, _ in flat if c not in topic.columns]
    if missing:
        raise LogError(f"topic {topic.name!r}: no column for field(s) {missing}")
    n = len(np.asarray(topic.columns["timestamp"]))
    dtype = np.dtype(
        [("msg_size", "<u2"), ("msg_type", "u1"), ("msg_id", "<u2")]
        + [(c, ULOG_TYPES[b]) for c, b in flat]
    )
    if dtype.itemsize - 3 > 0xFFFF:
        raise LogError(f"topic {topic.name!r}: message of {dtype.itemsize} bytes is too large")
    rec = np.empty(n, dtype=dtype)
    rec["msg_size"] = dtype.itemsize - 3
    rec["msg_type"] = ord("D")
    rec["msg_id"] = msg_id
    for col, base in flat:
        values = np.asarray(topic.columns[col])
        if values.shape != (n,):
            raise LogError(
                f"topic {topic.name!r}, column {col!r}: expected shape ({n},), got {values.shape}"
            )
        if base == "bool":
            values = values != 0
        elif base == "float":
            _check_float32(topic.name, col, values)
        else:
            _check_int_range(topic.name, col, base, values)
        rec[col] = values
    ts = rec["timestamp"].astype(np.uint64)
    if n > 1 and np.any(ts[1:] < ts[:-1]):
        i = int(np.argmax(ts[1:] < ts[:-1]))
        raise LogError(
            f"topic {topic.name!r}: timestamps must be non-decreasing, sample {i + 1}"
            f" ({ts[i + 1]} us) comes before sample {i} ({ts[i]} us)"
        )
    return rec.view(np.uint8).reshape(n, dtype.itemsize), ts


def _msg(msg_type: str, payload: bytes) -> bytes:
    """One ULog message: uint16 size, uint8 type, payload."""
    if len(payload) > 0xFFFF:
        raise LogError(f"ULog message '{msg_type}' of {len(payload)} bytes is too large")
    return struct.pack("<HB", len(payload), ord(msg_type)) + payload


def _key_value(key: str, value: str | int | float, *, param: bool) -> bytes:
    """Payload of an 'I' or 'P' message: uint8 key length, "type name", value bytes."""
    if not _NAME_RE.match(key):
        raise LogError(f"info/parameter key {key!r} is not a valid identifier")
    if isinstance(value, str) and not param:
        raw = value.encode("utf-8")
        type_key, val = f"char[{len(raw)}] {key}", raw
    elif isinstance(value, bool | int | np.integer):
        v = int(value)
        if -(2**31) <= v < 2**31 and not key.startswith("ver_"):
            type_key, val = f"int32_t {key}", struct.pack("<i", v)
        elif 0 <= v < 2**32:
            type_key, val = f"uint32_t {key}", struct.pack("<I", v)
        elif not param:
            type_key, val = f"int64_t {key}", struct.pack("<q", v)
        else:
            raise LogError(f"parameter {key!r} = {v} does not fit int32_t")
    elif isinstance(value, float | np.floating):
        if param:
            f = float(value)
            if not math.isfinite(f) or abs(f) > _FLOAT32_MAX:
                raise LogError(
                    f"parameter {key!r} = {f:g} does not fit a float32"
                    " (a finite value, |x| <= 3.4e38)"
                )
            type_key, val = f"float {key}", struct.pack("<f", f)
        else:
            type_key, val = f"double {key}", struct.pack("<d", float(value))
    else:
        kind = "parameter" if param else "info"
        raise LogError(f"{kind} {key!r}: expected int, float or str, got {type(value).__name__}")
    tk = type_key.encode("ascii")
    return struct.pack("<B", len(tk)) + tk + val


def _definitions(
    start_timestamp_us: int,
    topics: Sequence[TopicData],
    info: Mapping[str, str | int | float],
    parameters: Mapping[str, int | float],
) -> bytes:
    """Header, flag bits, formats, info, parameters and subscriptions."""
    parts = [_MAGIC, struct.pack("<BQ", _FILE_VERSION, start_timestamp_us)]
    parts.append(_msg("B", bytes(16) + struct.pack("<3Q", 0, 0, 0)))
    formats: dict[str, tuple[tuple[str, str], ...]] = {}
    for t in topics:
        if formats.setdefault(t.name, t.fields) != t.fields:
            raise LogError(f"topic {t.name!r}: instances have different field lists")
    for name, fields in formats.items():
        if not _NAME_RE.match(name):
            raise LogError(f"topic name {name!r} is not a valid identifier")
        text = name + ":" + "".join(f"{ty} {fn};" for ty, fn in fields)
        parts.append(_msg("F", text.encode("ascii")))
    parts.extend(_msg("I", _key_value(k, v, param=False)) for k, v in info.items())
    parts.extend(_msg("P", _key_value(k, v, param=True)) for k, v in parameters.items())
    seen: set[tuple[str, int]] = set()
    for msg_id, t in enumerate(topics):
        if (t.name, t.multi_id) in seen:
            raise LogError(f"topic {t.name!r} multi_id {t.multi_id} given twice")
        seen.add((t.name, t.multi_id))
        if not 0 <= t.multi_id <= 255:
            raise LogError(f"topic {t.name!r}: multi_id {t.multi_id} is outside 0..255")
        payload = struct.pack("<BH", t.multi_id, msg_id) + t.name.encode("ascii")
        parts.append(_msg("A", payload))
    return b"".join(parts)


def _merged_data(
    recs: Sequence[np.ndarray], stamps: Sequence[np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All records in one uint8 buffer ordered by timestamp (stable between topics).

    Returns the buffer, the sorted timestamps [us] and each record's end offset in the buffer.
    """
    sizes = np.array([r.shape[1] for r in recs], dtype=np.int64)
    counts = np.array([r.shape[0] for r in recs], dtype=np.int64)
    all_ts = np.concatenate(stamps) if stamps else np.zeros(0, np.uint64)
    topic_of = np.repeat(np.arange(len(recs)), counts)
    order = np.argsort(all_ts, kind="stable")
    rec_size = sizes[topic_of[order]]
    ends = np.cumsum(rec_size)
    starts = ends - rec_size
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    out = np.empty(int(ends[-1]) if ends.size else 0, dtype=np.uint8)
    first = 0
    for rec, count, size in zip(recs, counts, sizes, strict=True):
        my_starts = starts[rank[first : first + count]]
        cols = np.arange(size, dtype=np.int64)
        for c0 in range(0, int(count), _CHUNK_RECORDS):
            sl = slice(c0, c0 + _CHUNK_RECORDS)
            out[my_starts[sl, None] + cols] = rec[sl]
        first += int(count)
    return out, all_ts[order], ends


def write_ulog(
    path: Path | str,
    topics: Sequence[TopicData],
    *,
    start_timestamp_us: int,
    info: Mapping[str, str | int | float] = {},  # noqa: B006 - read only
    parameters: Mapping[str, int | float] = {},  # noqa: B006 - read only
    logged_messages: Sequence[tuple[int, int, str]] = (),
) -> None:
    """Write ``topics`` as a PX4-style ULog file at ``path``, atomically.

    ``logged_messages`` are ``(timestamp_us, level 0..7, text)``, merged into the data stream by
    timestamp. Raises :class:`LogError` when a field has no column, columns differ in length,
    a timestamp decreases, or a value does not fit its type.
    """
    path = Path(path)
    if not 0 <= int(start_timestamp_us) < 2**64:
        raise LogError(f"start_timestamp_us {start_timestamp_us} is outside uint64")
    built = [_records(t, i) for i, t in enumerate(topics)]
    head = _definitions(int(start_timestamp_us), topics, info, parameters)
    data, ts_sorted, ends = _merged_data([b[0] for b in built], [b[1] for b in built])
    logs = []
    for ts, level, text in sorted(logged_messages, key=lambda m: m[0]):
        if not 0 <= level <= 7:
            raise LogError(f"logged message level {level} is outside 0..7")
        payload = struct.pack("<BQ", ord("0") + level, int(ts)) + text.encode("utf-8")
        # a logged message goes after every data record with a timestamp <= its own
        k = int(np.searchsorted(ts_sorted, np.uint64(ts), side="right"))
        logs.append((int(ends[k - 1]) if k else 0, _msg("L", payload)))
    with atomic_open(path) as fh:
        fh.write(head)
        pos = 0
        for offset, msg in logs:
            fh.write(data[pos:offset].tobytes())
            fh.write(msg)
            pos = offset
        fh.write(data[pos:].tobytes())
