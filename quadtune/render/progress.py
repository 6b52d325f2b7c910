"""Progress bars on a terminal (stderr); none when stderr is not a terminal or output is JSON."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator
from typing import Any

__all__ = ["download_bar", "count_bar"]


def download_bar(enabled: bool, what: str) -> contextlib.AbstractContextManager[Any]:
    """A download bar: ``update(done_bytes, total_bytes | None)``."""
    if not enabled or not sys.stderr.isatty():
        return contextlib.nullcontext(None)
    from rich.console import Console
    from rich.progress import DownloadColumn, Progress, TransferSpeedColumn

    @contextlib.contextmanager
    def bar() -> Iterator[Callable[[int, int | None], None]]:
        cols = (*Progress.get_default_columns(), DownloadColumn(), TransferSpeedColumn())
        with Progress(*cols, transient=True, console=Console(stderr=True)) as prog:
            task = prog.add_task(f"downloading {what}", total=None)

            def update(done: int, total: int | None) -> None:
                prog.update(task, completed=done, total=total)

            yield update

    return bar()


def count_bar(enabled: bool, total: int) -> contextlib.AbstractContextManager[Any]:
    """A bar of items done: ``update(done, total)``."""
    if not enabled or not sys.stderr.isatty():
        return contextlib.nullcontext(None)
    from rich.console import Console
    from rich.progress import Progress

    @contextlib.contextmanager
    def bar() -> Iterator[Callable[[int, int], None]]:
        with Progress(transient=True, console=Console(stderr=True)) as prog:
            task = prog.add_task("analysing logs", total=total)

            def update(done: int, _total: int) -> None:
                prog.update(task, completed=done)

            yield update

    return bar()
