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
import math
import types
import typing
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


def parse_yaml(text: str, source: str) -> Any:
    """The data of a YAML text, or a ConfigError naming ``source`` and the line."""
    from ruamel.yaml.error import YAMLError

    try:
        return _yaml().load(text)
    except YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise ConfigError(f"{source}: YAML syntax error{where}: {problem}") from None


def read_yaml(path: Path, what: str = "config file") -> dict[str, Any]:
    """The YAML mapping at ``path``, or a ConfigError naming the file (``what`` it is)."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: {what} not found") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the {what} ({exc.strerror})") from None
    data = parse_yaml(text, str(path))
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of sections, got {type(data).__name__}")
    return data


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
    parts = key.split(".")
    node: Any = raw
    cls: Any = P.Scenario
    for depth, part in enumerate(parts[:-1]):
        cls = _field_type(cls, part, ".".join(parts[: depth + 1]), source)
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError(f"{source}: {'.'.join(parts[: depth + 1])}: expected a mapping")
    _field_type(cls, parts[-1], key, source)
    node[parts[-1]] = value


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


def _hints(cls: type) -> dict[str, Any]:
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
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{source}: {keypath}: expected a number, got {_show(value)}")
        if not math.isfinite(value):
            raise ConfigError(f"{source}: {keypath}: expected a finite number, got {value}")
        return float(value)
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
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_show(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, dict):
        return "a mapping"
    return repr(value)
