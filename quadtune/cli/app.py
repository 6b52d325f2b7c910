"""The ``quadtune`` command group: the commands, loaded on demand, and the one error funnel.

Each command is the function NAME of the module ``quadtune.cli.NAME``; the module, and the
library it calls, is imported only when that command runs or shows its help, so
``quadtune --help`` stays instant. The command list (``--help``, shell completion) reads each
command's docstring from its module's source without importing it.

Every error is one final ``error: ...`` line. quadtune's own errors
(:class:`~quadtune.core.errors.QuadtuneError`) exit with their code; usage errors (an unknown
option, a missing argument, a value of the wrong type) exit 2. Both are one line on stderr,
never typer's multi-line box or a traceback. Help shows plain metavars (PATH, FLOAT) instead of
typer's ``<path>`` type names.
"""

from __future__ import annotations

import ast
import difflib
import importlib
import importlib.util
import sys
import warnings
from collections.abc import Iterator, MutableMapping, Sequence
from pathlib import Path
from typing import Annotated, Any

import typer
from typer._click import Command, Context, HelpFormatter
from typer._click.shell_completion import CompletionItem
from typer.core import TyperCommand, TyperGroup
from typer.main import get_command_from_info
from typer.models import CommandInfo

from quadtune import __version__
from quadtune.cli.progress import warm_engine
from quadtune.core.errors import OutputError, QuadtuneError
from quadtune.fileio import reason
from quadtune.sim import jitcache

__all__ = ["COMMANDS", "Commands", "app", "main"]

#: The commands in the order ``quadtune --help`` lists them; ``quadtune.cli.NAME`` defines
#: each as its function NAME.
COMMANDS = ("simulate", "sweep", "design", "trim", "identify", "analyze", "upload", "fly", "sitl")

#: Plain metavars for typer's type names (``<path>`` -> PATH); flags get none.
_METAVARS = {"path": "PATH", "float": "FLOAT", "int": "INT", "str": "TEXT"}


def _suggest(name: str, possibilities: Sequence[str]) -> str:
    """`` (did you mean --json?)`` for a close option name, else nothing.

    Names are compared without their dashes, so ``--bogus`` does not "match" ``--out``.
    """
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


def _command_path(args: Sequence[str] | None) -> str:
    """``quadtune <command>`` for the command named in ``args`` (sys.argv by default)."""
    argv = list(sys.argv[1:] if args is None else args)
    name = next((a for a in argv if not a.startswith("-")), None)
    return f"quadtune {name}" if name in COMMANDS else "quadtune"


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


def _load(name: str) -> Command:
    """The command NAME as typer builds it from ``quadtune.cli.NAME``'s function NAME."""
    module = importlib.import_module(f"{__package__}.{name}")
    info = CommandInfo(callback=getattr(module, name))
    cmd = get_command_from_info(
        info,
        pretty_exceptions_short=app.pretty_exceptions_short,
        rich_markup_mode=app.rich_markup_mode,
    )
    _set_metavars(cmd)
    return cmd


def _listed(name: str) -> Command:
    """A stand-in with the command's name and help only, from its module's source (the
    command list and completion import no command module)."""
    spec = importlib.util.find_spec(f"{__package__}.{name}")
    assert spec is not None and spec.origin is not None, name
    tree = ast.parse(Path(spec.origin).read_text(encoding="utf-8"))
    doc = next(
        ast.get_docstring(node) or ""
        for node in tree.body
        if isinstance(node, ast.FunctionDef) and node.name == name
    )
    return TyperCommand(name=name, help=doc)


class _CommandTable(MutableMapping[str, Command]):
    """The group's commands by name: every name known, each command loaded on first use."""

    def __init__(self) -> None:
        self._loaded: dict[str, Command] = {}

    def __getitem__(self, name: str) -> Command:
        if name not in self._loaded:
            if name not in COMMANDS:
                raise KeyError(name)
            self._loaded[name] = _load(name)
        return self._loaded[name]

    def __contains__(self, name: object) -> bool:
        return name in COMMANDS or name in self._loaded

    def __setitem__(self, name: str, cmd: Command) -> None:
        self._loaded[name] = cmd

    def __delitem__(self, name: str) -> None:
        del self._loaded[name]

    def __iter__(self) -> Iterator[str]:
        yield from COMMANDS
        yield from (n for n in self._loaded if n not in COMMANDS)

    def __len__(self) -> int:
        return len(list(iter(self)))

    def summary(self, name: str) -> Command:
        """The loaded command, or a stand-in for its name and help."""
        return self._loaded.get(name) or _listed(name)


class Commands(TyperGroup):
    """The command group: commands loaded on demand, and the one place where errors become
    one ``error: ...`` line.

    quadtune errors exit with their own code; usage errors (an unknown option, a missing
    argument, a value of the wrong type) exit 2, also as one line on stderr.
    """

    def __init__(self, **attrs: Any) -> None:
        super().__init__(**attrs)
        self.commands = self.table = _CommandTable()

    def list_commands(self, ctx: Context | None) -> list[str]:
        return list(self.table)

    def format_commands(self, ctx: Context, formatter: HelpFormatter) -> None:
        """The command list of ``--help`` (typer's layout), from the commands' docstrings."""
        names = self.list_commands(ctx)
        limit = formatter.width - 6 - max(len(n) for n in names)
        rows = [(n, self.table.summary(n).get_short_help_str(limit)) for n in names]
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def shell_complete(self, ctx: Context, incomplete: str) -> list[CompletionItem]:
        """Command names (with their one-line help) and the group's own options."""
        results = [
            CompletionItem(n, help=self.table.summary(n).get_short_help_str())
            for n in self.list_commands(ctx)
            if n.startswith(incomplete)
        ]
        results.extend(Command.shell_complete(self, ctx, incomplete))
        return results

    def main(
        self,
        args: Sequence[str] | None = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        windows_expand_args: bool = True,
        **extra: Any,
    ) -> Any:
        _set_metavars(self)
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
                _usage_line(exc, _command_path(args)) if usage else f"error: {exc.format_message()}"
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
    return f"{exc.filename}: {reason(exc).lower()}"


def _echo_warnings(caught: list[Any] | None) -> None:
    """A Python warning that escaped a library (a defect): one ``warning: internal:`` line each."""
    for w in caught or ():
        first = (str(w.message).strip().splitlines() or [""])[0]
        typer.echo(f"warning: internal: {first}", err=True)


app = typer.Typer(
    cls=Commands,
    name="quadtune",
    help="Tune a structural-synthesis quadrotor trajectory controller and analyse PX4 flights.",
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # plain click help: "[default: ...]" and <angle> text stay as written
    context_settings={"max_content_width": 100},
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"quadtune {__version__}")
        raise typer.Exit()


def _warm_up(value: bool) -> None:
    if value:
        warm_engine()
        typer.echo(f"the simulator is compiled; numba's cache: {jitcache.cache_location()}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
    warm_up: Annotated[
        bool,
        typer.Option(
            "--warm-up",
            callback=_warm_up,
            is_eager=True,
            help="Compile the simulator now (once per machine, about 25 s), then exit.",
        ),
    ] = False,
) -> None:
    """Tune a structural-synthesis quadrotor trajectory controller and analyse PX4 flights."""


def main() -> None:
    """Console-script entry point; every error becomes one line in :class:`Commands`."""
    app()
