"""The command group behind ``quadtune`` and the options its commands share.

Every error is one ``error: ...`` line.

quadtune's own errors (:class:`~quadtune.core.errors.QuadtuneError`) exit with their code; usage
errors (an unknown option, a missing argument, a value of the wrong type) exit 2. Both are one
line on stderr, never typer's multi-line box or a traceback. Help shows plain metavars (PATH,
FLOAT) instead of typer's ``<path>`` type names.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Annotated, Any

import typer
from typer.core import TyperGroup

from quadtune.core.errors import OutputError, QuadtuneError

if TYPE_CHECKING:
    from quadtune.ulog.segments import HoverThresholds

__all__ = [
    "Commands",
    "ask_yes_no",
    "warm_engine",
    "MaxRateOpt",
    "MaxSpeedOpt",
    "MaxSpikeOpt",
    "MaxThrustStdOpt",
    "MinDurationOpt",
    "SetOpt",
    "TrimEndsOpt",
    "count_progress",
    "progress_bar",
    "thresholds",
]


#: Plain metavars for typer's type names (``<path>`` -> PATH); flags get none.
_METAVARS = {"path": "PATH", "float": "FLOAT", "int": "INT", "str": "TEXT"}


def _suggest(name: str, possibilities: Sequence[str]) -> str:
    """`` (did you mean --json?)`` for a close option name, else nothing.

    Names are compared without their dashes, so ``--bogus`` does not "match" ``--out``.
    """
    import difflib

    bare = {p.lstrip("-"): p for p in possibilities}
    close = difflib.get_close_matches(name.lstrip("-"), list(bare), n=3, cutoff=0.6)
    return f" (did you mean {' or '.join(bare[c] for c in close)}?)" if close else ""


def _usage_line(exc: typer.TyperException, fallback_path: str) -> str:
    """A usage error (bad option, missing argument) as one line, with where the help is."""
    name = getattr(exc, "option_name", None)
    if type(exc).__name__ == "NoSuchOption" and name:  # our own, stricter suggestions
        msg = f"no such option: {name}{_suggest(name, getattr(exc, 'possibilities', ()) or ())}"
    else:
        msg = exc.format_message().strip().rstrip(".")
        msg = msg[:1].lower() + msg[1:]
    ctx = getattr(exc, "ctx", None)
    where = ctx.command_path if ctx is not None else fallback_path
    return f"error: {where}: {' '.join(msg.split())}; see '{where} --help'"


def _command_path(group: TyperGroup, args: Sequence[str] | None) -> str:
    """``quadtune <command>`` for the command named in ``args`` (sys.argv by default)."""
    argv = list(sys.argv[1:] if args is None else args)
    name = next((a for a in argv if not a.startswith("-")), None)
    return f"quadtune {name}" if name in group.commands else "quadtune"


def _set_metavars(cmd: Any) -> None:
    """PATH, FLOAT, TEXT instead of typer's ``<path>``, ``<list[str]>``; flags show none."""
    for param in getattr(cmd, "params", ()):
        if param.metavar is not None or getattr(param, "is_flag", False):
            continue
        if param.param_type_name == "argument":  # LOG, not {LOG} <path>
            name = param.metavar = (param.name or "arg").upper()
            shown = name if param.required else f"[{name}]"
            param.display_type_rich = lambda ctx: None
            param.get_usage_pieces = lambda ctx, shown=shown: [shown]
            continue
        shown = str(param.display_type(None) or "").strip("<>").split("|")[0].strip()
        shown = shown.removesuffix(" range")
        param.metavar = "TEXT" if shown.startswith("list") else _METAVARS.get(shown, "VALUE")


class Commands(TyperGroup):
    """The command group: the one place where errors become one ``error: ...`` line.

    quadtune errors exit with their own code; usage errors (an unknown option, a missing
    argument, a value of the wrong type) exit 2, also as one line on stderr.
    """

    def main(
        self,
        args: Sequence[str] | None = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        windows_expand_args: bool = True,
        **extra: Any,
    ) -> Any:
        for cmd in [self, *self.commands.values()]:
            _set_metavars(cmd)
        try:  # prog_name: "quadtune" under ``python -m quadtune.cli`` too
            rv = super().main(
                args, prog_name or "quadtune", complete_var, False, windows_expand_args, **extra
            )
        except typer.TyperException as exc:  # click's exceptions (vendored by typer)
            if not standalone_mode:
                raise
            code = getattr(exc, "exit_code", 1)
            if type(exc).__name__ == "NoArgsIsHelpError":  # bare ``quadtune``: the help
                exc.show()  # type: ignore[attr-defined]
                sys.exit(code)
            usage = code == 2 and hasattr(exc, "ctx")
            line = (
                _usage_line(exc, _command_path(self, args))
                if usage
                else f"error: {exc.format_message()}"
            )
            typer.echo(line, err=True)
            sys.exit(code)
        except typer.Abort:
            if not standalone_mode:
                raise
            typer.echo("error: aborted", err=True)
            sys.exit(1)
        if not standalone_mode:
            return rv
        sys.exit(rv if isinstance(rv, int) else 0)

    def invoke(self, ctx: typer.Context) -> object:  # type: ignore[override]  # click's Context
        import warnings

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("default")
            # collected at garbage collection, whoever left the handle: not this input's doing
            warnings.simplefilter("ignore", ResourceWarning)
            try:
                result = super().invoke(ctx)
            except QuadtuneError as exc:
                _echo_warnings(caught)
                typer.echo(f"error: {exc}", err=True)
                ctx.exit(exc.exit_code)
            except OSError as exc:
                if exc.filename is None:  # not about a path: a defect, shown as one
                    _echo_warnings(caught)
                    raise
                _echo_warnings(caught)
                typer.echo(f"error: {_path_line(exc)}", err=True)
                ctx.exit(OutputError.exit_code)
            except BaseException:
                _echo_warnings(caught)
                raise
        _echo_warnings(caught)
        return result


def _path_line(exc: OSError) -> str:
    """A path error no check caught (e.g. a file system that fails mid-run): path and reason."""
    from quadtune.fileio import reason

    return f"{exc.filename}: {reason(exc).lower()}"


def _echo_warnings(caught: list[Any] | None) -> None:
    """A Python warning that escaped a library (a defect): one ``warning: internal:`` line each."""
    for w in caught or ():
        first = (str(w.message).strip().splitlines() or [""])[0]
        typer.echo(f"warning: internal: {first}", err=True)


# --- options shared by several commands ---------------------------------------------------

MaxSpeedOpt = Annotated[float, typer.Option("--max-speed", help="Hover: max speed |v|, m/s.")]
MaxRateOpt = Annotated[
    float, typer.Option("--max-rate", help="Hover: max body rate |omega|, deg/s.")
]
MaxThrustStdOpt = Annotated[
    float, typer.Option("--max-thrust-std", help="Hover: max rolling std of the thrust.")
]
MinDurationOpt = Annotated[
    float, typer.Option("--min-duration", help="Hover: min duration after trimming, s.")
]
TrimEndsOpt = Annotated[
    float, typer.Option("--trim-ends", help="Hover: seconds cut at each end (transients).")
]
MaxSpikeOpt = Annotated[
    float,
    typer.Option(
        "--max-spike", help="Hover: a criterion failing for less than this (s) is a spike."
    ),
]


def thresholds(
    max_speed: float,
    max_rate: float,
    max_thrust_std: float,
    min_duration: float,
    trim_ends: float,
    max_spike: float,
) -> HoverThresholds:
    """The hover-detection thresholds from the shared command-line options."""
    from quadtune.ulog.segments import HoverThresholds

    return HoverThresholds(
        max_speed_m_s=max_speed,
        max_rate_deg_s=max_rate,
        max_thrust_std=max_thrust_std,
        min_duration_s=min_duration,
        trim_s=trim_ends,
        max_spike_s=max_spike,
    )


SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", help="Override a config value: key.path=value (repeatable)."),
]


def progress_bar(enabled: bool):  # type: ignore[no-untyped-def]
    """A rich progress bar for runs over about a second (none for --json or non-TTY)."""
    import contextlib
    import time

    if not enabled or not sys.stderr.isatty():
        return contextlib.nullcontext(None)
    from rich.progress import Progress

    @contextlib.contextmanager
    def bar():  # type: ignore[no-untyped-def]
        start = time.perf_counter()
        from rich.console import Console

        with Progress(transient=True, disable=False, console=Console(stderr=True)) as prog:
            task = prog.add_task("simulating", total=1.0, visible=False)

            def update(frac: float) -> None:
                if time.perf_counter() - start > 1.0:
                    prog.update(task, completed=frac, visible=True)

            yield update

    return bar()


def count_progress(enabled: bool):  # type: ignore[no-untyped-def]
    """A rich progress bar with an ETA over runs (none for --json or when not on a terminal)."""
    import contextlib

    if not enabled or not sys.stderr.isatty():
        return contextlib.nullcontext(None)
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    @contextlib.contextmanager
    def bar():  # type: ignore[no-untyped-def]
        columns = ("runs", BarColumn(), MofNCompleteColumn(), "ETA", TimeRemainingColumn())
        with Progress(*columns, console=Console(stderr=True), transient=True) as prog:
            task = prog.add_task("sweep", total=None)

            def update(done: int, total: int) -> None:
                prog.update(task, completed=done, total=total)

            yield update

    return bar()


def ask_yes_no(question: str) -> bool:
    """``QUESTION [y/N]: `` on stderr and one line read from stdin; the prompt's line always ends.

    Unlike click's confirm nothing goes to stdout (``--json`` output stays JSON or nothing), and
    when the answer is not echoed (piped input, end of input) a newline ends the prompt's line
    before anything else is printed, an error line included.
    """
    sys.stderr.write(f"{question} [y/N]: ")
    sys.stderr.flush()
    answer = sys.stdin.readline()
    if not answer.endswith("\n") or not sys.stdin.isatty():
        sys.stderr.write("\n")
        sys.stderr.flush()
    return answer.strip().lower() in ("y", "yes")


def warm_engine() -> None:
    """Before the compiled loop's first use: on a cold numba cache (:mod:`quadtune.sim.jitcache`)
    say so, with a spinner on a terminal, while it compiles; on a warm one, nothing."""
    from quadtune.sim import jitcache

    if "quadtune.sim.loop" in sys.modules or jitcache.is_warm():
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
    import quadtune.sim.engine  # noqa: F401
