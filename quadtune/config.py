"""YAML scenario files to typed :class:`~quadtune.core.params.Scenario` values, with validation.

The YAML keys are the dataclass field names. Loading checks, and names in every error the file,
the key path, what was expected and what was found:

- unknown keys (with the nearest valid key as a suggestion);
- types (numbers, strings, choices, fixed-length vectors, lists of regions);
- ranges from the field metadata (``gt``, ``ge``, ``lt``, ``le``) and each section's ``check()``.

``--set key.path=value`` overrides are applied to the raw mapping before validation, so they get
the same checks; the value is parsed as YAML (``--set gains.k_f=2.5``,
``--set initial.pos_ned_m=[0,0,-1]``).

YAML is read with ruamel.yaml's safe loader (YAML 1.2: ``1e-3`` is a number, ``yes`` a string).
:func:`validate` is the one validator: any frozen dataclass whose fields are the YAML keys (the
scenario, the parameter map) goes through it.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import re
import types
import typing
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, TypeVar, get_args, get_origin

from quadtune.core import params as P
from quadtune.core.errors import ConfigError

T = TypeVar("T")


def load_config(path: Path | str, overrides: Sequence[str] = ()) -> P.Scenario:
    """Read, override and validate a scenario file."""
    path = Path(path)
    raw = read_yaml(path)
    for item in overrides:
        apply_override(raw, item, path)
    return build_scenario(raw, source=str(path))


def _yaml() -> Any:
    """ruamel.yaml's safe loader and dumper (pure Python: the same YAML 1.2 everywhere)."""
    from ruamel.yaml import YAML

    y = YAML(typ="safe", pure=True)
    y.default_flow_style = False
    y.representer.sort_base_mapping_type_on_output = False  # keep the dataclasses' field order
    return y


#: The guard of every YAML file quadtune reads (scenarios, the parameter map): at most this
#: many bytes, this many levels of nesting and this many values once aliases are expanded.
MAX_YAML_BYTES = 1 << 20
MAX_YAML_DEPTH = 50
MAX_YAML_VALUES = 100_000


def parse_yaml(text: str, source: str) -> Any:
    """The data of a YAML text, or a ConfigError naming ``source`` and the line.

    Bounded: nesting deeper than :data:`MAX_YAML_DEPTH`, aliases that refer to themselves and
    more than :data:`MAX_YAML_VALUES` values with aliases expanded (an alias bomb) are refused.
    """
    from ruamel.yaml.error import YAMLError

    y = _yaml()
    y.max_depth = MAX_YAML_DEPTH
    try:
        with warnings.catch_warnings():  # YAML 1.1's "1e9" is taken as the number it spells
            warnings.simplefilter("ignore")
            data = y.load(text)
    except YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "invalid YAML"
        if "maximum depth" in problem:
            problem = f"nested deeper than {MAX_YAML_DEPTH} levels"
        raise ConfigError(f"{source}: YAML syntax error{where}: {problem}") from None
    except RecursionError:
        raise ConfigError(f"{source}: nested deeper than {MAX_YAML_DEPTH} levels") from None
    except (ValueError, OverflowError) as exc:  # e.g. an integer of more than 4300 digits
        raise ConfigError(f"{source}: a value cannot be read ({_clip(str(exc))})") from None
    _check_shape(data, source)
    return data


def _check_shape(data: Any, source: str) -> None:
    """Refuse a self-referring alias, and more than MAX_YAML_VALUES values (aliases expanded)."""
    count = 0
    stack: list[tuple[Any, tuple[int, ...]]] = [(data, ())]
    while stack:
        node, ancestors = stack.pop()
        count += 1
        if count > MAX_YAML_VALUES:
            raise ConfigError(
                f"{source}: more than {MAX_YAML_VALUES} values once aliases are expanded"
                " (an alias bomb?)"
            )
        if isinstance(node, dict | list):
            if id(node) in ancestors:
                raise ConfigError(f"{source}: an alias refers to itself (a recursive anchor)")
            inner = (*ancestors, id(node))
            items = [*node.keys(), *node.values()] if isinstance(node, dict) else node
            stack.extend((v, inner) for v in items)


def read_yaml(path: Path, what: str = "config file") -> dict[str, Any]:
    """The YAML mapping at ``path``, or a ConfigError naming the file (``what`` it is).

    The one function that reads a YAML file: a regular file of at most :data:`MAX_YAML_BYTES`,
    UTF-8 (a byte-order mark is allowed), then :func:`parse_yaml`'s bounds.
    """
    from quadtune.fileio import read_text_regular

    text = read_text_regular(path, what, MAX_YAML_BYTES, ConfigError)
    raw = parse_yaml(text, str(path))
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: expected a mapping of sections, got {type(raw).__name__}")
    return raw


def apply_override(raw: dict[str, Any], item: str, source: Path | str = "--set") -> None:
    """Apply one ``key.path=value`` override to the raw mapping in place."""
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"--set {item!r}: expected key.path=value")
    try:
        value = parse_yaml(text, "--set") if text.strip() else None
    except ConfigError:
        raise ConfigError(f"--set {key}: cannot parse value {text!r}") from None
    set_value(raw, key, value, source)


def set_value(raw: dict[str, Any], key: str, value: Any, source: Path | str = "--set") -> None:
    """Set ``key.path`` (or one element, ``key.path[i]``) in the raw mapping, in place.

    The key path is checked against the dataclasses (unknown keys are errors); the value is
    checked later, with everything else, by :func:`build_scenario`.
    """
    key, index = _split_index(key, source)
    parts = key.split(".")
    node: Any = raw
    cls: Any = P.Scenario
    for depth, part in enumerate(parts[:-1]):
        cls = _field_type(cls, part, ".".join(parts[: depth + 1]), source)
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError(f"{source}: {'.'.join(parts[: depth + 1])}: expected a mapping")
    tp = _field_type(cls, parts[-1], key, source)
    if index is not None:
        value = _with_element(node.get(parts[-1], _default(cls, parts[-1])), tp, index, value)
        if value is None:
            raise ConfigError(f"{source}: {key}[{index}]: not an element of a fixed-length list")
    node[parts[-1]] = value


def field_type(key: str, source: Path | str = "--set") -> Any:
    """The type a ``key.path`` (or ``key.path[i]``: the element's) must have; unknown keys fail."""
    key, index = _split_index(key, source)
    cls: Any = P.Scenario
    for depth, part in enumerate(key.split(".")):
        cls = _field_type(cls, part, ".".join(key.split(".")[: depth + 1]), source)
    if index is None:
        return cls
    args = get_args(cls)
    if get_origin(cls) is tuple and len(args) == 2 and args[1] is Ellipsis:
        return args[0]
    if get_origin(cls) is not tuple or index >= len(args):
        raise ConfigError(f"{source}: {key}[{index}]: not an element of a fixed-length list")
    return args[index]


def _split_index(key: str, source: Path | str) -> tuple[str, int | None]:
    """``a.b[2]`` -> (``a.b``, 2); ``a.b`` -> (``a.b``, None)."""
    if not key.endswith("]"):
        return key, None
    base, _, idx = key[:-1].partition("[")
    if not idx.isdigit():
        raise ConfigError(f"{source}: {key}: expected key.path or key.path[index]")
    return base, int(idx)


def _default(cls: Any, name: str) -> Any:
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None if f.default is dataclasses.MISSING else f.default


def _with_element(current: Any, tp: Any, index: int, value: Any) -> list[Any] | None:
    """``current`` (a fixed-length list) with element ``index`` replaced, or None if it is not."""
    args = get_args(tp)
    if get_origin(tp) is not tuple or (len(args) == 2 and args[1] is Ellipsis):
        return None
    if index >= len(args) or not isinstance(current, list | tuple) or len(current) != len(args):
        return None
    out = list(current)
    out[index] = value
    return out


def build_scenario(raw: Mapping[str, Any], source: str = "<config>") -> P.Scenario:
    """Validate a raw mapping into a Scenario."""
    return _build(P.Scenario, raw, "", source)


def validate(cls: type[T], raw: Any, source: str) -> T:
    """Validate a raw mapping into the frozen dataclass ``cls`` (fields = YAML keys).

    Errors name ``source``, the key path, what was expected and what was found.
    """
    return _build(cls, raw, "", source)


def scenario_to_dict(scenario: P.Scenario) -> dict[str, Any]:
    """Plain-data form of a scenario (tuples as lists), for logs and JSON."""

    def plain(v: Any) -> Any:
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            return {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, tuple | list):
            return [plain(x) for x in v]
        return v

    return typing.cast(dict[str, Any], plain(scenario))


def scenario_to_yaml(scenario: P.Scenario) -> str:
    """The full, resolved scenario as YAML text."""
    import io

    out = io.StringIO()
    _yaml().dump(scenario_to_dict(scenario), out)
    return out.getvalue()


# --- the generic validator ----------------------------------------------------------------


def _hints(cls: Any) -> dict[str, Any]:
    """The resolved field types of a section (cached: sweeps validate thousands of runs)."""
    return _cached_hints(cls)


@functools.cache
def _cached_hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _field_type(cls: Any, name: str, keypath: str, source: Path | str) -> Any:
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise ConfigError(f"{source}: {keypath}: not a section with keys")
    hints = _hints(cls)
    if name not in hints:
        raise ConfigError(f"{source}: {keypath}: unknown key{_suggest(name, hints)}")
    return _strip_optional(hints[name])


def _suggest(name: str, valid: Mapping[str, Any] | Sequence[str]) -> str:
    close = difflib.get_close_matches(name, list(valid), n=1, cutoff=0.5)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    return f"{hint} (valid keys: {', '.join(valid)})"


def _strip_optional(tp: Any) -> Any:
    args = get_args(tp)
    if _is_union(tp) and type(None) in args:
        rest = [a for a in args if a is not type(None)]
        return rest[0] if len(rest) == 1 else tp
    return tp


def _is_union(tp: Any) -> bool:
    return get_origin(tp) in (typing.Union, types.UnionType)


def _join(prefix: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{prefix}[{key}]"
    return f"{prefix}.{key}" if prefix else key


def _build(cls: type[T], raw: Any, keypath: str, source: str) -> T:
    where = keypath or "top level"
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{source}: {where}: expected a mapping, got {_show(raw)}")
    hints = _hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    for key in raw:
        if key not in fields:
            raise ConfigError(
                f"{source}: {_join(keypath, str(key))}: unknown key{_suggest(str(key), fields)}"
            )
    for name, f in fields.items():
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if required and name not in raw:
            raise ConfigError(f"{source}: {_join(keypath, name)}: expected a value, found none")
    values = {}
    for name, value in raw.items():
        sub = _join(keypath, name)
        converted = _convert(hints[name], value, sub, source)
        _check_range(fields[name].metadata, converted, sub, source)
        values[name] = converted
    try:
        obj = cls(**values)
    except TypeError as exc:  # pragma: no cover - defensive
        raise ConfigError(f"{source}: {where}: {exc}") from None
    check = getattr(obj, "check", None)
    if check is not None:
        try:
            check()
        except ConfigError as exc:
            raise ConfigError(f"{source}: {_join(keypath, str(exc))}") from None
    return obj


def _convert(tp: Any, value: Any, keypath: str, source: str) -> Any:
    origin, args = get_origin(tp), get_args(tp)
    if _is_union(tp):
        if value is None and type(None) in args:
            return None
        return _convert(_strip_optional(tp), value, keypath, source)
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return _build(tp, {} if value is None else value, keypath, source)
    if origin is Literal:
        if value not in args:
            choices = ", ".join(repr(a) for a in args)
            raise ConfigError(f"{source}: {keypath}: expected one of {choices}, got {_show(value)}")
        return value
    if origin is tuple:
        return _convert_tuple(args, value, keypath, source)
    if origin in (dict, Mapping):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{source}: {keypath}: expected a mapping, got {_show(value)}")
        return {
            _convert(args[0], k, keypath, source): _convert(
                args[1], v, _join(keypath, str(k)), source
            )
            for k, v in value.items()
        }
    if tp is float:
        return _convert_float(value, keypath, source)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{source}: {keypath}: expected an integer, got {_show(value)}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{source}: {keypath}: expected true or false, got {_show(value)}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{source}: {keypath}: expected a string, got {_show(value)}")
        return value
    raise ConfigError(f"{source}: {keypath}: unsupported type {tp}")  # pragma: no cover


#: The largest finite float32: every config number may end up in a ULog column or parameter.
FLOAT32_MAX = 3.4028234663852886e38

#: A decimal number as a person writes it; YAML 1.1 (``%YAML 1.1``) reads ``1e9`` as a string.
_NUMBER_TEXT = re.compile(r"[-+]?(?:\d[\d_]*\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _convert_float(value: Any, keypath: str, source: str) -> float:
    """A finite float from a number, or from a string that spells a decimal number."""
    if isinstance(value, str) and _NUMBER_TEXT.fullmatch(value.strip()):
        value = float(value.replace("_", ""))
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{source}: {keypath}: expected a number, got {_show(value)}")
    try:
        number = float(value)
    except OverflowError:  # an integer beyond the float range
        number = math.inf
    if not math.isfinite(number) or abs(number) > FLOAT32_MAX:
        raise ConfigError(
            f"{source}: {keypath}: expected a finite number that fits a float32"
            f" (|x| <= 3.4e38: the ULog and PX4's parameters store float32), got {_show(value)}"
        )
    return number


def _convert_tuple(args: tuple[Any, ...], value: Any, keypath: str, source: str) -> tuple[Any, ...]:
    if not isinstance(value, list | tuple):
        raise ConfigError(f"{source}: {keypath}: expected a list, got {_show(value)}")
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(_convert(args[0], v, _join(keypath, i), source) for i, v in enumerate(value))
    if len(value) != len(args):
        raise ConfigError(
            f"{source}: {keypath}: expected a list of {len(args)} numbers, "
            f"got {len(value)} items {_show(value)}"
        )
    return tuple(
        _convert(a, v, _join(keypath, i), source)
        for i, (a, v) in enumerate(zip(args, value, strict=True))
    )


_OPS = {
    "gt": (">", lambda a, b: a > b),
    "ge": (">=", lambda a, b: a >= b),
    "lt": ("<", lambda a, b: a < b),
    "le": ("<=", lambda a, b: a <= b),
}


def _check_range(meta: Mapping[str, Any], value: Any, keypath: str, source: str) -> None:
    if value is None or not meta:
        return
    items = value if isinstance(value, tuple) else (value,)
    for op, bound in meta.items():
        sym, ok = _OPS[op]
        for item in items:
            if isinstance(item, int | float) and not ok(item, bound):
                raise ConfigError(
                    f"{source}: {keypath}: expected {sym} {bound:g}, got {_show(value)}"
                )


def _show(value: Any) -> str:
    """A value for an error line, at most about 80 characters."""
    if isinstance(value, list | tuple):
        return _clip("[" + ", ".join(_show(v) for v in value[:8]) + "]")
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**20:
        return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
    return _clip(repr(value))


def _clip(text: str, limit: int = 80) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."
