"""The parameter map: config fields -> PX4 parameter names, types, units and ranges.

``configs/px4_params.yaml`` is data, not code: each entry names a config field path
(``gains.k_f``, ``trim.torque_frd_nm[0]``), a parameter (at most 16 characters), its MAVLink type
(REAL32/INT32), unit, min/max and an optional enum mapping. The config's validator
(:func:`quadtune.config.validate`) checks it into a :class:`ParamMap`. :func:`plan_from_config`
turns a config into the values to write; :func:`check_against_vehicle` and :func:`diff` compare
them with the vehicle's list.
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
    REAL32,
    TYPE_BY_NAME,
    TYPE_NAMES,
    Value,
    decode,
    float32_repr,
    name_problem,
    same_value,
    value_problem,
)
from quadtune.px4 import param_meta
from quadtune.resources import default_param_map

DEFAULT_MAP = default_param_map()
_SEGMENT = re.compile(r"([A-Za-z_]\w*)((?:\[\d+\])*)$")

#: Limits of PX4 parameters beyond PX4's own metadata (:mod:`quadtune.px4.param_meta`, which
#: gives every stock parameter's published min/max). PX4 does not enforce either when a value
#: arrives over MAVLink, and the parameter protocol carries no min/max, so quadtune checks them
#: itself, on top of the map's range, for uploads (a restore puts back values the vehicle held,
#: and does not). Empty: the metadata has them all.
PX4_LIMITS: dict[str, tuple[float, float]] = {}


# --- the map -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MapEntry:
    """Config ``field`` goes to PX4 parameter ``name`` of ``type``, within [``min``, ``max``].

    The fields are the map's YAML keys; ``values`` turns a config choice into the stored number.
    """

    name: str
    field: str
    type: str  # a MAVLink parameter type name: REAL32, INT32, ... (any case)
    unit: str = ""
    min: float | None = None
    max: float | None = None
    values: dict[str, float] | None = None

    @property
    def param_type(self) -> int:
        """The MAVLink parameter type (MAV_PARAM_TYPE_*)."""
        return TYPE_BY_NAME[self.type.upper()]

    def check(self) -> None:
        if self.type.upper() not in TYPE_BY_NAME:
            raise ConfigError(f"type: expected one of {sorted(TYPE_BY_NAME)}, found {self.type!r}")
        problem = name_problem(self.name)
        if problem is not None:
            raise ConfigError(f"name: {problem}")
        if self.min is not None and self.max is not None and self.min > self.max:
            raise ConfigError(f"min: expected <= max ({self.max:g}), found {self.min:g}")


@dataclass(frozen=True)
class ParamMap:
    """A parameter map file: the ``params`` list, each name mapped once."""

    params: tuple[MapEntry, ...]

    def check(self) -> None:
        first: dict[str, int] = {}
        for i, e in enumerate(self.params):
            if e.name in first:
                raise ConfigError(
                    f"params[{i}].name: expected a name not mapped before, "
                    f"found {e.name} again (first at params[{first[e.name]}])"
                )
            first[e.name] = i


def load_param_map(path: Path | str | None = None) -> tuple[MapEntry, ...]:
    """Read and check a parameter map (default ``configs/px4_params.yaml``)."""
    from quadtune.config import read_yaml, validate

    path = Path(path) if path is not None else DEFAULT_MAP
    return validate(ParamMap, read_yaml(path, "parameter map"), str(path)).params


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
        if (e.min is not None and raw < e.min) or (e.max is not None and raw > e.max):
            lo, hi = -math.inf if e.min is None else e.min, math.inf if e.max is None else e.max
            problems.append(
                f"{e.field} ({e.name}) = {raw!r}: out of range, expected {lo:g}..{hi:g}"
            )
            continue
        value: Value = float(raw) if e.param_type == REAL32 else int(raw)
        problem = value_problem(value, e.param_type) or _limit_problem(e.name, value)
        if problem is not None:
            problems.append(f"{e.field} ({e.name}): {problem}")
            continue
        planned.append(Planned(e.name, value, e.param_type, e.field))
    if problems:
        raise ConfigError(f"{where}: " + "; ".join(problems))
    return planned, skipped


def _limit_problem(name: str, value: Value) -> str | None:
    lim = PX4_LIMITS.get(name) or param_meta.px4_range(name)
    if lim is None or lim[0] <= value <= lim[1]:
        return None
    return (
        f"{value:g} is outside PX4's published range {lim[0]:g}..{lim[1]:g} "
        f"({param_meta.px4_version()})"
    )


def check_plan(planned: Sequence[Planned], where: str = "plan", limits: bool = True) -> None:
    """Refuse a plan with any unwritable value, before the first write: names (1..16 printable
    ASCII), types, integer fit, finite float32, no name twice, and (``limits``) PX4's
    published limits.

    Every problem is listed in one ConfigError naming ``where`` and each value's source.
    """
    problems: list[str] = []
    seen: set[str] = set()
    for p in planned:
        shown = str(p.name)[:20]
        at = f"{p.source} ({shown})" if p.source else shown
        problem = (
            name_problem(p.name)
            or value_problem(p.value, p.param_type)
            or (_limit_problem(p.name, p.value) if limits else None)
            or (f"{p.name} planned twice" if p.name in seen else None)
        )
        seen.add(p.name)
        if problem is not None:
            problems.append(f"{at}: {problem}")
    if problems:
        listed = problems[:10] + ([f"and {len(problems) - 10} more"] if len(problems) > 10 else [])
        raise ConfigError(f"{where}: " + "; ".join(listed) + " (nothing written)")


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
