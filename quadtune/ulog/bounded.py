"""pyulog with bounds: a log's own format definitions cannot make the parse hang or explode.

pyulog flattens each logged topic's format (nested types, arrays of nested types) into one
field per element before it reads a single sample. A damaged or hostile definition (an array
of 65535 structs, each with arrays of structs, or a type that contains itself) makes that
billions of fields: hours and gigabytes, or a ``RecursionError``. :class:`BoundedULog` checks
every topic's format before pyulog flattens it, without allocating, and skips the topic
(with a warning) when it breaks one of:

- :data:`MAX_FORMAT_DEPTH` levels of nested types (PX4 logs use 1);
- :data:`MAX_FORMAT_FIELDS` flattened fields (PX4 logs use at most a few hundred);
- 65535 bytes per message, the most a ULog message can hold (its size is a uint16).

The file itself is bounded by :data:`MAX_LOG_BYTES` (override: ``QUADTUNE_MAX_LOG_BYTES``):
pyulog holds the subscribed topics' data in memory, about the file's size, before numpy
arrays of it are made.
"""

from __future__ import annotations

import os
from typing import Any

from pyulog import ULog

__all__ = ["BoundedULog", "FormatBoundError", "max_log_bytes"]

MAX_FORMAT_DEPTH = 8
MAX_FORMAT_FIELDS = 4096
MAX_MESSAGE_BYTES = 0xFFFF
MAX_LOG_BYTES = 2 << 30


def max_log_bytes() -> int:
    """The largest log read [bytes]: ``QUADTUNE_MAX_LOG_BYTES`` if set, else MAX_LOG_BYTES."""
    text = os.environ.get("QUADTUNE_MAX_LOG_BYTES", "").strip()
    return int(text) if text.isdigit() else MAX_LOG_BYTES


class FormatBoundError(Exception):
    """A topic's format is beyond the bounds; the message says which and how."""


def check_format(name: str, formats: dict[str, Any]) -> None:
    """Raise FormatBoundError if flattening format ``name`` breaks a bound (no allocation)."""
    memo: dict[str, tuple[int, int]] = {}

    def size(type_name: str, depth: int, path: tuple[str, ...]) -> tuple[int, int]:
        """(flattened fields, bytes) of one type."""
        if type_name in memo:
            return memo[type_name]
        if type_name in path:
            raise FormatBoundError(f"topic {name!r}: type {type_name!r} contains itself")
        if depth > MAX_FORMAT_DEPTH:
            raise FormatBoundError(
                f"topic {name!r}: types nested deeper than {MAX_FORMAT_DEPTH} levels"
            )
        fmt = formats.get(type_name)
        if fmt is None:  # pyulog's own KeyError: a corrupt subscription, skipped
            raise KeyError(type_name)
        n_fields = n_bytes = 0
        for type_str, array_size, _ in fmt.fields:
            count = max(int(array_size), 1)
            if type_str in ULog._UNPACK_TYPES:
                f, b = 1, ULog._UNPACK_TYPES[type_str][1]
            else:
                f, b = size(type_str, depth + 1, (*path, type_name))
            n_fields += count * f
            n_bytes += count * b
            if n_fields > MAX_FORMAT_FIELDS or n_bytes > MAX_MESSAGE_BYTES:
                raise FormatBoundError(
                    f"topic {name!r}: its format flattens to more than {MAX_FORMAT_FIELDS}"
                    f" fields or {MAX_MESSAGE_BYTES} bytes (a ULog message holds at most"
                    f" {MAX_MESSAGE_BYTES} bytes)"
                )
        memo[type_name] = (n_fields, n_bytes)
        return n_fields, n_bytes

    size(name, 0, ())


class BoundedULog(ULog):
    """:class:`pyulog.ULog` whose topic formats are bounded (see the module docstring).

    A subscription whose format breaks a bound is skipped like any corrupt message (pyulog's
    ``file_corruption``); what was wrong is in :attr:`bound_errors`, one line per topic.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.bound_errors: list[str] = []
        errors = self.bound_errors

        class AddLogged(ULog._MessageAddLogged):
            def _parse_format(self, message_formats: dict[str, Any]) -> None:
                try:
                    check_format(self.message_name, message_formats)
                except FormatBoundError as exc:
                    errors.append(str(exc))
                    raise ValueError(str(exc)) from None  # pyulog: a corrupt message, skipped
                super()._parse_format(message_formats)

        self._MessageAddLogged = AddLogged  # pyulog builds subscriptions via self
        super().__init__(*args, **kwargs)
