"""The parameter map: config fields -> PX4 parameter names, types, units and ranges.

``configs/px4_params.yaml`` is data, not code: each entry names a config field path
(``gains.k_f``, ``trim.torque_frd_nm[0]``), a parameter (at most 16 characters), its MAVLink type
(REAL32/INT32), unit, min/max and an optional enum mapping. :func:`plan_from_config` turns a
config into the values to write; :func:`check_against_vehicle` and :func:`diff` compare them with
the vehicle's list.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quadtune.core.errors import ConfigError, VehicleStateError
from quadtune.mavlink.params import (
    NAME_MAX,
    REAL32,
    TYPE_BY_NAME,
    TYPE_NAMES,
    Value,
    decode,
    encode,
    float32_repr,
    same_value,
)
from quadtune.resources import default_param_map

DEFAULT_MAP = default_param_map()
_SEGMENT = re.compile(r"([A-Za-z_]\w*)((?:\[\d+\])*)$")


# --- the map -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MapEntry:
    """Config field ``field`` goes to parameter ``name`` of ``param_type``, within [lo, hi]."""

    name: str
    field: str
    param_type: int
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    values: Mapping[str, int | float] | None = None  # config choice -> stored number


def load_param_map(path: Path | str | None = None) -> tuple[MapEntry, ...]:
    """Read and check a parameter map (default ``configs/px4_params.yaml``)."""
    import yaml

    path = Path(path) if path is not None else DEFAULT_MAP
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: parameter map not found") from None
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"{path}: cannot read the parameter map ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("params"), list):
        raise ConfigError(f"{path}: expected a mapping with a 'params' list, found {type(data)}")
    entries: list[MapEntry] = []
    seen: set[str] = set()
    known = {"name", "field", "type", "unit", "min", "max", "values"}
    for i, item in enumerate(data["params"]):
        at = f"{path}: params[{i}]"
        if not isinstance(item, dict) or not {"name", "field", "type"} <= item.keys():
            raise ConfigError(f"{at}: expected a mapping with name, field and type, found {item!r}")
        if extra := sorted(set(item) - known):
            raise ConfigError(f"{at}: unknown keys {extra}; expected some of {sorted(known)}")
        name = str(item["name"])
        if not name.isascii() or not 0 < len(name) <= NAME_MAX:
            raise ConfigError(
                f"{at}: parameter name {name!r} has {len(name)} characters, "
                f"expected 1..{NAME_MAX} ASCII"
            )
        if name in seen:
            raise ConfigError(f"{at}: {name} is mapped twice")
        seen.add(name)
        ptype = TYPE_BY_NAME.get(str(item["type"]).upper())
        if ptype is None:
            raise ConfigError(
                f"{at}: {name}: expected type in {sorted(TYPE_BY_NAME)}, found {item['type']!r}"
            )
        values = item.get("values")
        if values is not None and not isinstance(values, dict):
            raise ConfigError(f"{at}: {name}: expected 'values' as a mapping, found {values!r}")
        lo, hi = _num(item.get("min"), f"{at}: min"), _num(item.get("max"), f"{at}: max")
        vals = {str(k): v for k, v in values.items()} if values else None
        entries.append(MapEntry(name, str(item["field"]), ptype, str(item.get("unit", "")), lo, hi,
                                vals))  # fmt: skip
    return tuple(entries)


def _num(v: Any, at: str) -> float | None:
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ConfigError(f"{at}: expected a number, found {v!r}")
    return float(v)


def resolve_field(obj: Any, path: str) -> Any:
    """Walk ``a.b[0]`` through attributes (or mapping keys) and indices of ``obj``."""
    node = obj
    for part in path.split("."):
        m = _SEGMENT.match(part)
        if m is None:
            raise ConfigError(f"field path {path!r}: cannot parse {part!r}")
        key = m.group(1)
        if isinstance(node, Mapping):
            if key not in node:
                raise ConfigError(f"field path {path!r}: no key {key!r} in the config")
            node = node[key]
        elif hasattr(node, key):
            node = getattr(node, key)
        else:
            raise ConfigError(f"field path {path!r}: the config has no field {key!r}")
        for idx in re.findall(r"\[(\d+)\]", m.group(2)):
            try:
                node = node[int(idx)]
            except (IndexError, TypeError, KeyError):
                raise ConfigError(f"field path {path!r}: no element [{idx}]") from None
    return node


# --- plans, checks, diffs ------------------------------------------------------------------------


@dataclass(frozen=True)
class Planned:
    """One value to put on the vehicle; ``source`` says where it came from."""

    name: str
    value: Value
    param_type: int
    source: str = ""


@dataclass(frozen=True)
class Change:
    """Current → new for one parameter; ``changed`` is False when equal after float32 rounding."""

    name: str
    old: Value
    new: Value
    param_type: int
    changed: bool

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "old": _json_num(float32_repr(self.old, self.param_type)),
            "new": _json_num(float32_repr(self.new, self.param_type)),
            "type": TYPE_NAMES[self.param_type],
            "changed": self.changed,
        }


def _json_num(v: Value) -> Value | str | None:
    return v if not isinstance(v, float) or math.isfinite(v) else str(v)


def plan_from_config(
    cfg: Any, pmap: Sequence[MapEntry], where: str = "config"
) -> tuple[list[Planned], list[str]]:
    """The planned values and the skipped notes; every bad value is reported in one error."""
    planned: list[Planned] = []
    skipped: list[str] = []
    problems: list[str] = []
    for e in pmap:
        raw = resolve_field(cfg, e.field)
        if raw is None:
            skipped.append(f"{e.name}: {e.field} is not set")
            continue
        if e.values is not None:
            if str(raw) not in e.values:
                problems.append(f"{e.field} = {raw!r}: expected one of {sorted(e.values)}")
                continue
            raw = e.values[str(raw)]
        if isinstance(raw, bool) or not isinstance(raw, int | float):
            problems.append(f"{e.field} ({e.name}): expected a number, found {raw!r}")
            continue
        if not math.isfinite(raw):
            problems.append(f"{e.field} ({e.name}): expected a finite value, found {raw!r}")
            continue
        if e.param_type != REAL32 and not float(raw).is_integer():
            problems.append(f"{e.field} ({e.name}): expected an integer, found {raw!r}")
            continue
        if (e.lo is not None and raw < e.lo) or (e.hi is not None and raw > e.hi):
            lo, hi = -math.inf if e.lo is None else e.lo, math.inf if e.hi is None else e.hi
            problems.append(
                f"{e.field} ({e.name}) = {raw!r}: out of range, expected {lo:g}..{hi:g}"
            )
            continue
        value: Value = float(raw) if e.param_type == REAL32 else int(raw)
        try:
            encode(value, e.param_type)
        except ConfigError as exc:
            problems.append(f"{e.field} ({e.name}): {exc}")
            continue
        planned.append(Planned(e.name, value, e.param_type, e.field))
    if problems:
        raise ConfigError(f"{where}: " + "; ".join(problems))
    return planned, skipped


def check_against_vehicle(planned: Sequence[Planned], current: Mapping[str, Any]) -> None:
    """Raise VehicleStateError listing every missing name and every type mismatch at once."""
    missing = [p.name for p in planned if p.name not in current]
    wrong = [
        f"{p.name} is {TYPE_NAMES.get(current[p.name].param_type, current[p.name].param_type)}"
        f" on the vehicle, the map says {TYPE_NAMES[p.param_type]}"
        for p in planned
        if p.name in current and current[p.name].param_type != p.param_type
    ]
    parts = []
    if missing:
        parts.append(f"{len(missing)} parameter(s) missing on the vehicle: {', '.join(missing)}")
    if wrong:
        parts.append("type mismatch: " + "; ".join(wrong))
    if parts:
        raise VehicleStateError("; ".join(parts) + " (nothing written)")


def diff(planned: Sequence[Planned], current: Mapping[str, Any]) -> list[Change]:
    """Current → new for every planned value, float32-aware."""
    out = []
    for p in planned:
        pv = current[p.name]
        old = decode(pv.raw, pv.param_type)
        out.append(
            Change(p.name, old, p.value, p.param_type, not same_value(old, p.value, p.param_type))
        )
    return out
