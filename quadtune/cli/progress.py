"""What a terminal shows while work runs, on stderr: progress bars and the compile note.

Every bar is none (a ``None`` callback) when stderr is not a terminal or the output is JSON.
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Callable, Iterator
from typing import Any

import typer

from quadtune.sim import jitcache

__all__ = ["download_bar", "logs_bar", "simulation_bar", "sweep_bar", "warm_engine"]


@contextlib.contextmanager
def _progress(*columns: Any, what: str, total: float | None, visible: bool = True) -> Iterator[Any]:
    """A transient rich bar on stderr and its task: ``(progress, task)``."""
    from rich.console import Console
    from rich.progress import Progress

    with Progress(*columns, transient=True, console=Console(stderr=True)) as prog:
        yield prog, prog.add_task(what, total=total, visible=visible)


def _on_terminal(enabled: bool) -> bool:
    return enabled and sys.stderr.isatty()


def simulation_bar(enabled: bool) -> contextlib.AbstractContextManager[Any]:
    """A bar of one run for runs over about a second: ``update(fraction_done)``."""
    if not _on_terminal(enabled):
        return contextlib.nullcontext(None)

    @contextlib.contextmanager
    def bar() -> Iterator[Callable[[float], None]]:
        start = time.perf_counter()
        with _progress(what="simulating", total=1.0, visible=False) as (prog, task):

            def update(frac: float) -> None:
                if time.perf_counter() - start > 1.0:
                    prog.update(task, completed=frac, visible=True)

            yield update

    return bar()


def sweep_bar(enabled: bool) -> contextlib.AbstractContextManager[Any]:
    """A bar with an ETA over runs: ``update(done, total)``."""
    if not _on_terminal(enabled):
        return contextlib.nullcontext(None)
    from rich.progress import BarColumn, MofNCompleteColumn, TimeRemainingColumn

    @contextlib.contextmanager
    def bar() -> Iterator[Callable[[int, int], None]]:
        columns = ("runs", BarColumn(), MofNCompleteColumn(), "ETA", TimeRemainingColumn())
        with _progress(*columns, what="sweep", total=None) as (prog, task):

            def update(done: int, total: int) -> None:
                prog.update(task, completed=done, total=total)

            yield update

    return bar()


def logs_bar(enabled: bool, total: int) -> contextlib.AbstractContextManager[Any]:
    """A bar of logs analysed: ``update(done, total)``."""
    if not _on_terminal(enabled):
        return contextlib.nullcontext(None)

    @contextlib.contextmanager
    def bar() -> Iterator[Callable[[int, int], None]]:
        with _progress(what="analysing logs", total=total) as (prog, task):

            def update(done: int, _total: int) -> None:
                prog.update(task, completed=done)

            yield update

    return bar()


def download_bar(enabled: bool, what: str) -> contextlib.AbstractContextManager[Any]:
    """A download bar: ``update(done_bytes, total_bytes | None)``."""
    if not _on_terminal(enabled):
        return contextlib.nullcontext(None)
    from rich.progress import DownloadColumn, Progress, TransferSpeedColumn

    @contextlib.contextmanager
    def bar() -> Iterator[Callable[[int, int | None], None]]:
        cols = (*Progress.get_default_columns(), DownloadColumn(), TransferSpeedColumn())
        with _progress(*cols, what=f"downloading {what}", total=None) as (prog, task):

            def update(done: int, total: int | None) -> None:
                prog.update(task, completed=done, total=total)

            yield update

    return bar()


def warm_engine() -> None:
    """Before the compiled loop's first use: on a cold numba cache (:mod:`quadtune.sim.jitcache`)
    say so, with a spinner on a terminal, while it compiles; on a warm one, nothing."""
    if "quadtune.sim.compiled_loop" in sys.modules or jitcache.is_warm():
        return
    typer.echo(
        f"note: compiling the simulator (first run on this machine, about {jitcache.COMPILE_S} s)",
        err=True,
    )
    if sys.stderr.isatty():
        from rich.console import Console

        with Console(stderr=True).status("compiling the simulator"):
            _compile_engine()
    else:
        _compile_engine()


def _compile_engine() -> None:
    """Import the compiled loop: numba compiles its signatures (or loads them from the cache)."""
    import quadtune.sim.compiled_run  # noqa: F401
