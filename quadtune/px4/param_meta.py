"""PX4's own parameter metadata (type, default, min, max, unit), bundled from one PX4 build.

``px4_params.json`` beside this module holds every parameter of the PX4 SITL build named in
:data:`PX4_VERSION` (its ``etc/extras/parameters.json``; ``tools/extract_px4_params.py``
regenerates it). PX4 does not enforce min/max for a value set over MAVLink, and the parameter
protocol carries none, so this is where a range check gets PX4's range.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from importlib import resources
from typing import Any


@dataclass(frozen=True)
class ParamMeta:
    """One PX4 parameter's metadata; ``min``/``max`` None where PX4 publishes none."""

    name: str
    param_type: str  # "REAL32" or "INT32"
    default: float | int | None
    min: float | None
    max: float | None
    unit: str


@cache
def _bundle() -> dict[str, Any]:
    text = resources.files(__package__).joinpath("px4_params.json").read_text(encoding="utf-8")
    return dict(json.loads(text))


@cache
def _version() -> str:
    return str(_bundle()["source"]).split(",")[0]


def px4_version() -> str:
    """The PX4 build the metadata came from (e.g. ``PX4-Autopilot a70a5583931d (2025-08-18)``)."""
    return _version()


def meta(name: str) -> ParamMeta | None:
    """The metadata of PX4 parameter ``name``, None if this PX4 version has no such parameter."""
    row = _bundle()["parameters"].get(name)
    if row is None:
        return None
    kind, default, lo, hi, unit = row
    return ParamMeta(name, kind, default, lo, hi, unit)


def px4_range(name: str) -> tuple[float, float] | None:
    """PX4's published (min, max) of ``name`` (an open side is +-inf); None if it has none."""
    m = meta(name)
    if m is None or (m.min is None and m.max is None):
        return None
    return (float("-inf") if m.min is None else m.min, float("inf") if m.max is None else m.max)


def names() -> frozenset[str]:
    """Every parameter name of this PX4 version."""
    return frozenset(_bundle()["parameters"])
