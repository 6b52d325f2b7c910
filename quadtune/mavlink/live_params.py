"""The TRJ_* parameters ``fly`` serves, from the parameter map, and how a change reaches a config.

The map (``configs/px4_params.yaml``) is the only source of names, types and ranges: every
entry is served with the value the running config has, and an accepted PARAM_SET becomes a new
frozen scenario with that one field replaced.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import fields, is_dataclass, replace
from typing import Any

from quadtune.core.errors import ConfigError
from quadtune.core.params import Scenario
from quadtune.mavlink.parammap import MapEntry, plan_from_config
from quadtune.mavlink.params import Value

_PART = re.compile(r"([A-Za-z_]\w*)(?:\[(\d+)\])?$")


def served_table(scenario: Scenario, pmap: Sequence[MapEntry]) -> dict[str, tuple[int, Value]]:
    """name -> (MAV_PARAM_TYPE, value) for every mapped field the scenario sets, in map order."""
    planned, _skipped = plan_from_config(scenario, pmap, where="fly")
    return {p.name: (p.param_type, p.value) for p in planned}


def ranges(pmap: Sequence[MapEntry]) -> dict[str, tuple[float | None, float | None]]:
    """name -> (min, max) of the map, for the server's validator."""
    return {e.name: (e.min, e.max) for e in pmap}


def config_value(entry: MapEntry, value: Value) -> Any:
    """The config value a parameter value stands for (enum numbers back to their choice)."""
    if entry.values is None:
        return float(value)
    for choice, number in entry.values.items():
        if number == value:
            return choice
    raise ConfigError(f"{entry.name} = {value!r}: expected one of {sorted(entry.values.values())}")


def scenario_with(scenario: Scenario, entry: MapEntry, value: Value) -> Scenario:
    """A copy of ``scenario`` with ``entry.field`` set from the parameter ``value``."""
    new: Scenario = _set(scenario, entry.field.split("."), config_value(entry, value))
    return new


def _set(node: Any, parts: list[str], value: Any) -> Any:
    m = _PART.match(parts[0])
    if m is None or not is_dataclass(node) or m.group(1) not in {f.name for f in fields(node)}:
        raise ConfigError(f"parameter map field {'.'.join(parts)!r}: not a config field")
    key, idx = m.group(1), m.group(2)
    child = getattr(node, key)
    if idx is not None:
        items = list(child)
        items[int(idx)] = value if len(parts) == 1 else _set(items[int(idx)], parts[1:], value)
        new = tuple(items)
    else:
        new = value if len(parts) == 1 else _set(child, parts[1:], value)
    return replace(node, **{key: new})  # type: ignore[type-var]
