"""Safe formulas in ``x`` and ``y``: parse, differentiate symbolically, evaluate.

The text is parsed with :func:`ast.parse` and only a whitelist of node types is accepted:
numbers, the names ``x``, ``y``, ``pi``, ``e``, the operators ``+ - * / **`` (and unary minus),
and calls of the functions in :data:`FUNCTIONS` by bare name. Anything else (attribute access,
subscripts, lambdas, comprehensions, keyword arguments, other names such as ``__import__``) is a
:class:`~quadtune.core.errors.ConfigError`. The text is never passed to ``eval`` or ``exec``:
the tree is converted to a small symbolic form, differentiated exactly, and evaluated by a
tape of shared subexpressions (:func:`compile_tape`), with ``math`` (scalars) or ``numpy``
(arrays).
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from quadtune.core.errors import ConfigError

# A node is a tuple: ("c", value) | ("x",) | ("y",) | (op, a, b) for op in + - * / ^
# | ("neg", a) | ("fn", name, a) | ("fn2", name, a, b).
Node = tuple[Any, ...]

FUNCTIONS = ("sin", "cos", "tan", "exp", "log", "sqrt", "abs", "atan", "sinh", "cosh", "tanh")
FUNCTIONS2 = ("atan2", "hypot")
CONSTANTS = {"pi": math.pi, "e": math.e}
_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "^"}
MAX_LENGTH = 2000
MAX_DEPTH = 60

ZERO: Node = ("c", 0.0)
ONE: Node = ("c", 1.0)


def parse(text: str, where: str = "trajectory.expression") -> Node:
    """Parse a formula into a node, refusing anything outside the whitelist."""
    if not isinstance(text, str) or not text.strip():
        raise ConfigError(f"{where}: expected a formula in x and y, got {text!r}")
    if len(text) > MAX_LENGTH:
        raise ConfigError(f"{where}: formula longer than {MAX_LENGTH} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError, MemoryError, RecursionError) as exc:
        msg = getattr(exc, "msg", None) or "nested too deeply"
        raise ConfigError(f"{where}: cannot parse {text!r}: {msg}") from None
    try:
        return _convert(tree.body, where, 0)
    except FoldError as exc:
        raise ConfigError(f"{where}: {text!r}: {exc}") from None


class FoldError(ConfigError):
    """A constant part of a formula has no finite real value (overflow, domain, 1/0)."""


def _refuse(node: ast.AST, where: str, what: str) -> ConfigError:
    col = getattr(node, "col_offset", None)
    at = f" at column {col + 1}" if col is not None else ""
    return ConfigError(
        f"{where}: {what}{at} is not allowed; use x, y, numbers, + - * / ** and "
        f"{', '.join(FUNCTIONS + FUNCTIONS2)}"
    )


def _convert(node: ast.AST, where: str, depth: int) -> Node:
    if depth > MAX_DEPTH:
        raise ConfigError(f"{where}: formula nested deeper than {MAX_DEPTH} levels")
    d = depth + 1
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, int | float):
            raise _refuse(node, where, f"constant {node.value!r}")
        try:
            value = float(node.value)
        except OverflowError:  # an integer literal beyond the float range
            value = math.inf
        if not math.isfinite(value):
            raise FoldError(f"the number at column {node.col_offset + 1} overflows")
        return ("c", value)
    if isinstance(node, ast.Name):
        if node.id in ("x", "y"):
            return (node.id,)
        if node.id in CONSTANTS:
            return ("c", CONSTANTS[node.id])
        raise _refuse(node, where, f"name {node.id!r}")
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        return simplify(
            (_BINOPS[type(node.op)], _convert(node.left, where, d), _convert(node.right, where, d))
        )
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        inner = _convert(node.operand, where, d)
        return simplify(("neg", inner)) if isinstance(node.op, ast.USub) else inner
    if isinstance(node, ast.Call):
        return _convert_call(node, where, d)
    raise _refuse(node, where, type(node).__name__)


def _convert_call(node: ast.Call, where: str, depth: int) -> Node:
    if not isinstance(node.func, ast.Name):
        raise _refuse(node, where, "a call of a non-name (e.g. attribute access)")
    name = node.func.id
    if node.keywords:
        raise _refuse(node, where, "keyword arguments")
    if name not in FUNCTIONS + FUNCTIONS2:
        raise _refuse(node, where, f"function {name!r}")
    args = [_convert(a, where, depth) for a in node.args]
    if name in FUNCTIONS and len(args) == 1:
        return simplify(("fn", name, args[0]))
    if name in FUNCTIONS2 and len(args) == 2:
        return simplify(("fn2", name, args[0], args[1]))
    raise _refuse(node, where, f"function {name!r} with {len(args)} argument(s)")


# --- simplification and differentiation ---------------------------------------------


def _is_c(n: Node, v: float | None = None) -> bool:
    return n[0] == "c" and (v is None or n[1] == v)


def simplify(n: Node) -> Node:
    """Fold constants and drop 0/1 identities (one level; children are already simple)."""
    op = n[0]
    if op in ("+", "-", "*", "/", "^"):
        a, b = n[1], n[2]
        if _is_c(a) and _is_c(b):
            return ("c", _apply2(op, a[1], b[1]))
        if op == "+":
            return b if _is_c(a, 0.0) else a if _is_c(b, 0.0) else n
        if op == "-":
            return simplify(("neg", b)) if _is_c(a, 0.0) else a if _is_c(b, 0.0) else n
        if op == "*":
            if _is_c(a, 0.0) or _is_c(b, 0.0):
                return ZERO
            return b if _is_c(a, 1.0) else a if _is_c(b, 1.0) else n
        if op == "/":
            return ZERO if _is_c(a, 0.0) else a if _is_c(b, 1.0) else n
        if op == "^":
            return ONE if _is_c(b, 0.0) else a if _is_c(b, 1.0) else n
    if op == "neg":
        a = n[1]
        if _is_c(a):
            return ("c", -a[1])
        return a[1] if a[0] == "neg" else n
    if op == "fn" and _is_c(n[2]):
        return ("c", _finite(_MATH1[n[1]](n[2][1]), n))
    return n


def _finite(value: float, n: Node) -> float:
    """A folded constant, or a FoldError naming the subexpression ``n``."""
    if not math.isfinite(value):
        what = "is not a finite real number" if math.isnan(value) else "overflows"
        raise FoldError(f"the constant part {to_text(n)} {what}")
    return value


def _apply2(op: str, a: float, b: float) -> float:
    n = (op, ("c", a), ("c", b))
    if op == "+":
        return _finite(a + b, n)
    if op == "-":
        return _finite(a - b, n)
    if op == "*":
        return _finite(a * b, n)
    if op == "/":
        if b == 0.0:
            raise FoldError(f"the constant part {to_text(n)} divides by zero")
        return _finite(_div_s(a, b), n)
    return _finite(_pow_s(a, b), n)


def _add(a: Node, b: Node) -> Node:
    return simplify(("+", a, b))


def _sub(a: Node, b: Node) -> Node:
    return simplify(("-", a, b))


def _mul(a: Node, b: Node) -> Node:
    return simplify(("*", a, b))


def _div(a: Node, b: Node) -> Node:
    return simplify(("/", a, b))


def _pow(a: Node, b: Node) -> Node:
    return simplify(("^", a, b))


def _fn(name: str, a: Node) -> Node:
    return simplify(("fn", name, a))


def _neg(a: Node) -> Node:
    return simplify(("neg", a))


def diff(n: Node, var: str) -> Node:
    """Exact symbolic derivative of ``n`` with respect to ``var`` ('x' or 'y')."""
    op = n[0]
    if op == "c":
        return ZERO
    if op in ("x", "y"):
        return ONE if op == var else ZERO
    if op == "neg":
        return _neg(diff(n[1], var))
    if op in ("+", "-"):
        return simplify((op, diff(n[1], var), diff(n[2], var)))
    if op == "*":
        a, b = n[1], n[2]
        return _add(_mul(diff(a, var), b), _mul(a, diff(b, var)))
    if op == "/":
        a, b = n[1], n[2]
        num = _sub(_mul(diff(a, var), b), _mul(a, diff(b, var)))
        return _div(num, _pow(b, ("c", 2.0)))
    if op == "^":
        return _diff_pow(n[1], n[2], var)
    if op == "fn":
        return _mul(_dfn(n[1], n[2]), diff(n[2], var))
    return _diff_fn2(n[1], n[2], n[3], var)


def _diff_pow(a: Node, b: Node, var: str) -> Node:
    da = diff(a, var)
    if _is_c(b):
        return _mul(_mul(b, _pow(a, ("c", b[1] - 1.0))), da)
    db = diff(b, var)
    # d(a^b) = a^b * (db * ln a + b * da / a)
    return _mul(_pow(a, b), _add(_mul(db, _fn("log", a)), _div(_mul(b, da), a)))


def _dfn(name: str, a: Node) -> Node:
    """Outer derivative f'(a)."""
    two = ("c", 2.0)
    table: dict[str, Callable[[], Node]] = {
        "sin": lambda: _fn("cos", a),
        "cos": lambda: _neg(_fn("sin", a)),
        "tan": lambda: _add(ONE, _pow(_fn("tan", a), two)),
        "exp": lambda: _fn("exp", a),
        "log": lambda: _div(ONE, a),
        "sqrt": lambda: _div(("c", 0.5), _fn("sqrt", a)),
        "abs": lambda: _fn("sign", a),
        "sign": lambda: ZERO,
        "atan": lambda: _div(ONE, _add(ONE, _pow(a, two))),
        "sinh": lambda: _fn("cosh", a),
        "cosh": lambda: _fn("sinh", a),
        "tanh": lambda: _sub(ONE, _pow(_fn("tanh", a), two)),
    }
    return table[name]()


def _diff_fn2(name: str, a: Node, b: Node, var: str) -> Node:
    da, db = diff(a, var), diff(b, var)
    r2 = _add(_pow(a, ("c", 2.0)), _pow(b, ("c", 2.0)))
    if name == "atan2":  # atan2(a, b): (b da - a db) / (a^2 + b^2)
        return _div(_sub(_mul(b, da), _mul(a, db)), r2)
    return _div(_add(_mul(a, da), _mul(b, db)), ("fn2", "hypot", a, b))  # hypot


# --- evaluation ------------------------------------------------------------------------


def _sign(v: float) -> float:
    return 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)


def _ieee(g: Callable[[float], float]) -> Callable[[float], float]:
    """``g`` with IEEE results instead of exceptions: NaN off its domain, inf on overflow."""

    def f(u: float) -> float:
        try:
            return g(u)
        except ValueError:  # math domain error: log(-1), sqrt(-1)
            return math.nan
        except OverflowError:  # exp(1000), sinh(-1000)
            return math.copysign(math.inf, u) if g is math.sinh else math.inf

    return f


def _div_s(a: float, b: float) -> float:
    """a / b for floats with IEEE results (inf or NaN for b = 0)."""
    try:
        return a / b
    except ZeroDivisionError:
        return math.copysign(math.inf, a) * math.copysign(1.0, b) if a else math.nan


def _pow_s(a: float, b: float) -> float:
    """a ** b for floats, real like numpy's: NaN for a < 0 and fractional b, inf on overflow."""
    try:
        r = a**b
    except OverflowError:
        return math.inf if a > 0 or float(b).is_integer() and b % 2 == 0 else -math.inf
    except ZeroDivisionError:  # 0 ** negative
        return math.inf
    return math.nan if isinstance(r, complex) else float(r)


_MATH1: dict[str, Callable[[float], float]] = {
    "sin": _ieee(math.sin),
    "cos": _ieee(math.cos),
    "tan": _ieee(math.tan),
    "exp": _ieee(math.exp),
    "log": _ieee(math.log),
    "sqrt": _ieee(math.sqrt),
    "abs": abs,
    "atan": math.atan,
    "sinh": _ieee(math.sinh),
    "cosh": _ieee(math.cosh),
    "tanh": math.tanh,
    "sign": _sign,
}
_NP1: dict[str, Callable[[Any], Any]] = {
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "exp": np.exp,
    "log": np.log,
    "sqrt": np.sqrt,
    "abs": np.abs,
    "atan": np.arctan,
    "sinh": np.sinh,
    "cosh": np.cosh,
    "tanh": np.tanh,
    "sign": np.sign,
}
_MATH2 = {"atan2": math.atan2, "hypot": math.hypot}
_NP2 = {"atan2": np.arctan2, "hypot": np.hypot}

_OPS2: dict[str, Callable[[Any, Any], Any]] = {
    "+": lambda a, b: a + b,
    "-": lambda a, b: a - b,
    "*": lambda a, b: a * b,
    "/": lambda a, b: a / b,
    "^": lambda a, b: a**b,
    "sq": lambda a, b: a * a,
}
#: The scalar (``math``) tape's operators: IEEE results, never an exception or a complex.
_OPS2_S: dict[str, Callable[[Any, Any], Any]] = {**_OPS2, "/": _div_s, "^": _pow_s}


def _flatten(
    nodes: tuple[Node, ...],
) -> tuple[list[float], list[tuple[int, str, str, int, int]], tuple[int, ...]]:
    """The DAG of ``nodes`` as a tape: (template, program, outputs).

    Equal subtrees are equal tuples, so the nodes form a DAG; it is flattened in topological
    order. ``template`` holds x, y (slots 0, 1) and the constants; each program entry is
    (slot, kind, name, argument slot a, argument slot b) with kind one of "neg", "fn", "fn2",
    "sq" or "op" (name: + - * / ^ or the function's name).
    """
    slots: dict[Node, int] = {("x",): 0, ("y",): 1}
    template: list[float] = [0.0, 0.0]
    program: list[tuple[int, str, str, int, int]] = []

    def slot(n: Node) -> int:
        if n in slots:
            return slots[n]
        op = n[0]
        if op == "c":
            template.append(n[1])
            slots[n] = len(template) - 1
            return slots[n]
        if op == "neg":
            entry = ("neg", "", slot(n[1]), 0)
        elif op == "fn":
            a = slot(n[2])
            entry = ("fn", n[1], a, a)
        elif op == "fn2":
            entry = ("fn2", n[1], slot(n[2]), slot(n[3]))
        elif op == "^" and n[2] == ("c", 2.0):
            a = slot(n[1])
            entry = ("sq", "", a, a)
        else:
            entry = ("op", op, slot(n[1]), slot(n[2]))
        template.append(0.0)
        slots[n] = len(template) - 1
        program.append((slots[n], *entry))
        return slots[n]

    outputs = tuple(slot(n) for n in nodes)
    return template, program, outputs


def compile_tape(
    nodes: tuple[Node, ...], vectorised: bool = False
) -> Callable[[Any, Any], tuple[Any, ...]]:
    """One function (x, y) -> values of all ``nodes``, each shared subexpression computed once.

    The DAG's tape (:func:`_flatten`) is run by a short loop with ``math`` or ``numpy``.
    """
    f1 = _NP1 if vectorised else _MATH1
    f2 = _NP2 if vectorised else _MATH2
    ops = _OPS2 if vectorised else _OPS2_S
    template_f, entries, outputs = _flatten(nodes)
    template: list[Any] = list(template_f)
    program: list[tuple[int, Callable[[Any, Any], Any], int, int]] = []
    for i, kind, name, a, b in entries:
        if kind == "neg":
            fn: Callable[[Any, Any], Any] = _neg2
        elif kind == "fn":
            fn = _unary(f1[name])
        elif kind == "fn2":
            fn = f2[name]
        else:
            fn = ops["sq" if kind == "sq" else name]
        program.append((i, fn, a, b))

    def run(x: Any, y: Any) -> tuple[Any, ...]:
        v = template.copy()
        v[0] = x
        v[1] = y
        for i, fn, a, b in program:
            v[i] = fn(v[a], v[b])
        return tuple(v[o] for o in outputs)

    return run


# Source templates of the generated tape; {a} and {b} are argument names, never user text.
_SRC_FN = {name: f"math.{name}({{a}})" for name in FUNCTIONS if name != "abs"}
_SRC_FN["abs"] = "abs({a})"
_SRC_FN["sign"] = "(1.0 if {a} > 0 else (-1.0 if {a} < 0 else 0.0))"
_SRC_FN2 = {"atan2": "math.atan2({a}, {b})", "hypot": "math.hypot({a}, {b})"}
_SRC_OP = {op: "{a} " + op + " {b}" for op in "+-*/"}
_SRC_OP["^"] = "{a} ** {b}"


def tape_source(nodes: tuple[Node, ...], name: str = "tape") -> tuple[str, tuple[float, ...]]:
    """Python source of ``def name(x, y, c, out)`` writing every node's value into ``out``.

    Generated from the validated tree only: names are ``x``, ``y``, ``v<slot>`` and ``c[<k>]``,
    operators and calls come from fixed tables; constants are not written into the text but read
    from ``c`` (returned alongside), so formulas that differ only in their numbers share one
    source (and one compiled function). The operations and their order are those of
    :func:`compile_tape`, so both give the same floats.
    """
    template, program, outputs = _flatten(nodes)
    computed = {entry[0] for entry in program}
    names = ["x", "y"]
    consts: list[float] = []
    for k in range(2, len(template)):
        if k in computed:
            names.append(f"v{k}")
        else:
            names.append(f"c[{len(consts)}]")
            consts.append(template[k])
    lines = [f"def {name}(x, y, c, out):"]
    for i, kind, fname, a, b in program:
        args = {"a": names[a], "b": names[b]}
        if kind == "neg":
            code = f"-{names[a]}"
        elif kind == "fn":
            code = _SRC_FN[fname].format(**args)
        elif kind == "fn2":
            code = _SRC_FN2[fname].format(**args)
        elif kind == "sq":
            code = f"{names[a]} * {names[a]}"
        else:
            code = _SRC_OP[fname].format(**args)
        lines.append(f"    v{i} = {code}")
    lines += [f"    out[{k}] = {names[o]}" for k, o in enumerate(outputs)]
    return "\n".join(lines) + "\n", tuple(consts)


def _unary(g: Callable[[Any], Any]) -> Callable[[Any, Any], Any]:
    def apply(u: Any, _: Any) -> Any:
        return g(u)

    return apply


def _neg2(a: Any, _: Any) -> Any:
    return -a


def to_text(n: Node) -> str:
    """Readable infix text of a node (for messages and logs)."""
    op = n[0]
    if op == "c":
        return f"{n[1]:.12g}"
    if op in ("x", "y"):
        return op
    if op == "neg":
        return f"-({to_text(n[1])})"
    if op == "fn":
        return f"{n[1]}({to_text(n[2])})"
    if op == "fn2":
        return f"{n[1]}({to_text(n[2])}, {to_text(n[3])})"
    sym = "**" if op == "^" else op
    return f"({to_text(n[1])} {sym} {to_text(n[2])})"
