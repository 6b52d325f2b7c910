"""Every result as JSON, terminal text (rich) and HTML; nothing here computes or draws.

:func:`console` is the one place where the terminal is set up: when stdout is not a terminal
(a pipe, a file, a test runner) the width is raised to at least ``min_width`` columns, so tables
are not wrapped to the 80-column default, and further when a table's column names need it
(a name is never cut).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rich.console import Console, RenderableType

#: Columns of a terminal table when stdout is not a terminal.
PIPE_WIDTH = 110


def console(min_width: int = PIPE_WIDTH) -> Console:
    """A rich console on stdout, at least ``min_width`` wide when it is not a terminal."""
    from rich.console import Console

    out = Console()
    if not out.is_terminal:
        out.width = max(out.width, min_width)
    return out


def print_renderables(items: Iterable[RenderableType], min_width: int = PIPE_WIDTH) -> None:
    """Print to stdout; plain strings are text, never rich markup ("[a, b]" stays as it is)."""
    from rich.text import Text

    out = console(min_width)
    for item in items:  # text lines are not wrapped when piped: a line stays one line
        if isinstance(item, str):
            out.print(Text(item), soft_wrap=not out.is_terminal)
        else:
            if not out.is_terminal:
                _keep_headers(out, item)
            out.print(item)


def _keep_headers(out: Console, item: RenderableType) -> None:
    """Piped, a table's column names are never cut ("significa…"): each column is at least as
    wide as its name, and the console widens to fit the table's narrowest layout."""
    from rich.cells import cell_len
    from rich.measure import Measurement
    from rich.table import Table

    if not isinstance(item, Table):
        return
    for col in item.columns:
        name = col.header if isinstance(col.header, str) else str(col.header)
        col.min_width = max(col.min_width or 0, max(map(cell_len, name.splitlines() or [""])))
    need = Measurement.get(out, out.options.update(max_width=10_000), item).minimum
    if need > out.width:
        out.width = need
