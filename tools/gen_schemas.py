"""Regenerate docs/schemas/*.json: a JSON Schema of the result behind each command's --json.

    python tools/gen_schemas.py          # write docs/schemas/
    python tools/gen_schemas.py --check  # exit 1 when a checked-in schema is stale

Each command's ``--json`` document is built from one frozen result (a dataclass in
quadtune/commands/ or quadtune/mavlink/) by one function of quadtune/render/, or by the
command itself. The result class is found from that function's own type annotations, so a
moved or renamed class is followed, and its fields, their types and their comments become a
JSON Schema (2020-12): nested dataclasses under ``$defs``, ``float`` as number or null (a
document has null where a number cannot be computed), paths as strings, arrays and tuples as
arrays. The keys each printed document holds are defined on the command's docs page.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import json
import sys
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "schemas"

#: command -> (the function whose annotations name the result, that parameter or "return",
#: the --json document the command prints).
DOCUMENTS: dict[str, tuple[str, str, str]] = {
    "simulate": ("quadtune.commands.simulate:run_simulation", "return", "metrics.json"),
    "sweep": ("quadtune.commands.sweep:sweep", "return", "DIR/summary.json"),
    "design": ("quadtune.render.design:design_json", "r", "quadtune design --json"),
    "trim": ("quadtune.render.trim:trim_json", "run", "quadtune trim --json"),
    "identify": ("quadtune.render.identify:identify_json", "r", "quadtune identify --json"),
    "analyze": ("quadtune.render.analyze:result_to_json", "r", "quadtune.analyze/1"),
    "analyze-many": ("quadtune.render.analyze_many:table_json", "res", "quadtune.analyze-many/1"),
    "upload": ("quadtune.render.upload:upload_json", "res", "quadtune upload --json"),
    "fly": ("quadtune.render.fly:fly_json", "r", "quadtune.fly/1"),
    "sitl": ("quadtune.render.sitl:sitl_json", "res", "quadtune sitl --json"),
}


def _function(spec: str) -> Callable[..., Any]:
    module, _, name = spec.partition(":")
    return getattr(importlib.import_module(module), name)  # type: ignore[no-any-return]


def result_class(spec: str, param: str) -> type:
    """The dataclass a document is built from, read from the function's annotations."""
    fn = _function(spec)
    hint = _hints(fn)[param]
    if not dataclasses.is_dataclass(hint):
        raise SystemExit(f"{spec}: {param} is {hint!r}, not a dataclass")
    return hint  # type: ignore[return-value]


def _namespace(obj: Any) -> dict[str, Any]:
    """The module's globals plus the names it imports only for type checking."""
    module = sys.modules[obj.__module__]
    ns = dict(vars(module))
    tree = ast.parse(inspect.getsource(module))
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for imp in node.body:
                if isinstance(imp, ast.ImportFrom) and imp.module:
                    mod = importlib.import_module(imp.module)
                    ns.update({a.asname or a.name: getattr(mod, a.name) for a in imp.names})
                elif isinstance(imp, ast.Import):
                    for a in imp.names:
                        ns[a.asname or a.name] = importlib.import_module(a.name)
    return ns


def _hints(obj: Any) -> dict[str, Any]:
    return typing.get_type_hints(obj, globalns=_namespace(obj))


def field_comments(cls: type) -> dict[str, str]:
    """``name: type  # comment`` and ``#: comment`` lines of a dataclass, by field name."""
    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    out: dict[str, str] = {}
    pending: list[str] = []
    for line in source.splitlines()[1:]:
        text = line.strip()
        if text.startswith("#:"):
            pending.append(text[2:].strip())
            continue
        name, colon, rest = text.partition(":")
        if colon and name.isidentifier() and not text.startswith(("def ", "@", "#")):
            comment = rest.partition("  # ")[2].strip()
            words = [*pending, comment] if comment else pending
            if words:
                out[name] = " ".join(words)
        pending = [] if not text.startswith("#") else pending
    return out


class Builder:
    """Type hints to JSON Schema, dataclasses collected once under ``$defs``."""

    def __init__(self) -> None:
        self.defs: dict[str, Any] = {}

    def dataclass_schema(self, cls: type) -> dict[str, Any]:
        hints = _hints(cls)
        comments = field_comments(cls)
        props: dict[str, Any] = {}
        required: list[str] = []
        for f in dataclasses.fields(cls):  # type: ignore[arg-type]
            schema = dict(self.schema(hints.get(f.name, Any)))
            if f.name in comments:
                schema["description"] = comments[f.name]
            props[f.name] = schema
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                required.append(f.name)
        doc = (inspect.getdoc(cls) or "").split("\n\n")[0]
        out: dict[str, Any] = {"type": "object", "title": cls.__name__}
        if doc and not doc.startswith(f"{cls.__name__}("):  # not dataclass's generated one
            out["description"] = " ".join(doc.split())
        out["x-python"] = f"{cls.__module__}.{cls.__qualname__}"
        out["properties"] = props
        out["required"] = required
        return out

    def ref(self, cls: type) -> dict[str, Any]:
        if cls.__name__ not in self.defs:
            self.defs[cls.__name__] = {}  # a placeholder against recursion
            self.defs[cls.__name__] = self.dataclass_schema(cls)
        return {"$ref": f"#/$defs/{cls.__name__}"}

    def schema(self, tp: Any) -> dict[str, Any]:  # noqa: C901 - one branch per kind of type
        origin = typing.get_origin(tp)
        args = typing.get_args(tp)
        if tp is Any or tp is object:
            return {}
        if tp is type(None):
            return {"type": "null"}
        if origin in (typing.Union, types.UnionType):
            return _union([self.schema(a) for a in args])
        if origin is typing.Literal:
            return {"enum": list(args)}
        if dataclasses.is_dataclass(tp) and isinstance(tp, type):
            return self.ref(tp)
        if tp is bool:
            return {"type": "boolean"}
        if tp is int:
            return {"type": "integer"}
        if tp is float:
            return {"type": ["number", "null"]}
        if tp is str:
            return {"type": "string"}
        if isinstance(tp, type) and issubclass(tp, Path):
            return {"type": "string", "description": "a path"}
        if _is_ndarray(tp):
            return {"type": "array", "items": {"type": ["number", "null", "array"]}}
        if origin is tuple:
            if len(args) == 2 and args[1] is Ellipsis:
                return {"type": "array", "items": self.schema(args[0])}
            if args:
                items = [self.schema(a) for a in args]
                return {"type": "array", "prefixItems": items, "minItems": len(items)}
            return {"type": "array"}
        if origin in (list, set, frozenset, Sequence) or tp in (list, tuple, set):
            return {"type": "array", "items": self.schema(args[0]) if args else {}}
        if origin in (dict, Mapping) or tp is dict:
            return {"type": "object", "additionalProperties": self.schema(args[1]) if args else {}}
        name = getattr(tp, "__qualname__", repr(tp))
        return {"description": f"{getattr(tp, '__module__', '')}.{name}".lstrip(".")}


def _is_ndarray(tp: Any) -> bool:
    import numpy as np

    return tp is np.ndarray or typing.get_origin(tp) is np.ndarray


def _union(parts: list[dict[str, Any]]) -> dict[str, Any]:
    """Simple types joined into one ``type`` list; anything else as ``anyOf``."""
    if all(set(p) == {"type"} for p in parts):
        names: list[str] = []
        for p in parts:
            for t in p["type"] if isinstance(p["type"], list) else [p["type"]]:
                if t not in names:
                    names.append(t)
        return {"type": names}
    return {"anyOf": parts}


def document_schema(command: str) -> dict[str, Any]:
    spec, param, document = DOCUMENTS[command]
    cls = result_class(spec, param)
    b = Builder()
    top = b.dataclass_schema(cls)
    where = "returned by" if param == "return" else "rendered by"
    top["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    top["$id"] = f"{command}.json"
    top["title"] = f"quadtune {command}: {cls.__name__}"
    top["description"] = (
        f"The result behind {document}: {cls.__module__}.{cls.__qualname__}, {where} "
        f"{spec.replace(':', '.')}. " + top.get("description", "")
    ).strip()
    top.pop("x-python", None)
    ordered = {k: top[k] for k in ("$schema", "$id", "title", "description") if k in top}
    ordered |= {k: v for k, v in top.items() if k not in ordered}
    if b.defs:
        ordered["$defs"] = dict(sorted(b.defs.items()))
    return ordered


def render_all() -> dict[str, str]:
    """file name -> text, for every command in :data:`DOCUMENTS`."""
    return {
        f"{command}.json": json.dumps(document_schema(command), indent=2) + "\n"
        for command in DOCUMENTS
    }


def main(argv: list[str]) -> int:
    files = render_all()
    if "--check" in argv:
        stale = [n for n, text in files.items() if _read(OUT / n) != text]
        stale += [p.name for p in OUT.glob("*.json") if p.name not in files]
        if stale:
            names = ", ".join(sorted(stale))
            print(f"docs/schemas is stale ({names}): run python tools/gen_schemas.py")
            return 1
        return 0
    OUT.mkdir(parents=True, exist_ok=True)
    for p in OUT.glob("*.json"):
        if p.name not in files:
            p.unlink()
    for name, text in files.items():
        (OUT / name).write_text(text, encoding="utf-8")
    print(f"wrote {len(files)} schemas into {OUT.relative_to(ROOT)}")
    return 0


def _read(path: Path) -> str | None:
    return path.read_text(encoding="utf-8") if path.is_file() else None


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main(sys.argv[1:]))
