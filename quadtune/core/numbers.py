"""Small numeric helpers shared by every JSON document: finite floats or ``None``.

JSON has no NaN or infinity; quadtune writes ``null`` for a value that could not be computed
(no samples, no setpoint). These two functions are the one place that rule is applied.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from numpy.typing import ArrayLike

__all__ = ["finite_or_none", "finite_list", "finite_tree", "json_safe", "fixed"]


def finite_or_none(x: float | None) -> float | None:
    """``float(x)`` when finite, else ``None`` (NaN, +-inf and ``None`` itself)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def fixed(x: float | None, digits: int = 1, missing: str = "-") -> str:
    """``x`` with ``digits`` decimals, never ``-0.0`` (a value that rounds to zero is ``0.0``);
    ``missing`` for None, NaN and infinities."""
    if x is None or not math.isfinite(float(x)):
        return missing
    return f"{round(float(x), digits) + 0.0:.{digits}f}"


def finite_list(xs: Iterable[float] | ArrayLike) -> list[float | None]:
    """:func:`finite_or_none` of each element of a 1-D sequence or array."""
    import numpy as np

    return [finite_or_none(x) for x in np.asarray(xs, dtype=float).ravel()]


def finite_tree(doc: Any) -> Any:
    """A copy of a JSON document (dicts, lists, numbers) with every non-finite float ``None``."""
    if isinstance(doc, dict):
        return {k: finite_tree(v) for k, v in doc.items()}
    if isinstance(doc, list | tuple):
        return [finite_tree(v) for v in doc]
    if isinstance(doc, float):
        return finite_or_none(doc)
    return doc


def json_safe(value: Any) -> Any:
    """``value`` with every non-finite float as ``None`` and numpy scalars as Python ones.

    Integers stay integers (``2632``, not ``2632.0``); mappings and sequences are walked, so the
    result always passes ``json.dumps(..., allow_nan=False)``.
    """
    import numpy as np

    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return [json_safe(v) for v in value.tolist()]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return finite_or_none(float(value))
    return value
