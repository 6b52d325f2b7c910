"""One contract for every command: usage errors, exit codes in --help, help text, completion."""

from __future__ import annotations

import re

import pytest
from helpers.timing import scaled_s
from typer.testing import CliRunner

from quadtune.cli import app

runner = CliRunner()
COMMANDS = ("simulate", "design", "sweep", "trim", "identify", "analyze", "upload", "sitl", "fly")


@pytest.mark.parametrize("command", COMMANDS)
def test_an_unknown_option_is_one_error_line_without_a_wrong_suggestion(command):
    res = runner.invoke(app, [command, "x", "--bogus"])
    assert res.exit_code == 2
    assert res.stderr.splitlines() == [
        f"error: quadtune {command}: no such option: --bogus; see 'quadtune {command} --help'"
    ]


def test_a_close_option_name_is_suggested():
    res = runner.invoke(app, ["analyze", "x", "--jsno"])
    assert res.exit_code == 2 and "(did you mean --json?)" in res.stderr


@pytest.mark.parametrize(
    ("args", "what"),
    [
        (["trim", "x", "--method"], "option '--method' requires an argument"),
        (["trim", "x", "--max-speed", "fast"], "invalid value for '--max-speed'"),
        (["simulate"], "missing argument 'CONFIG'"),
        (["nosuchcommand"], "no such command 'nosuchcommand'"),
    ],
)
def test_every_usage_error_is_one_line_with_exit_2(args, what):
    res = runner.invoke(app, args)
    assert res.exit_code == 2
    (line,) = res.stderr.splitlines()
    assert line.startswith("error: quadtune") and what in line, line


@pytest.mark.parametrize("command", COMMANDS)
def test_help_lists_exit_codes_defaults_and_no_type_names(command):
    res = runner.invoke(app, [command, "--help"])
    assert res.exit_code == 0
    text = res.stdout
    codes = text.split("Exit codes:", 1)[1].split("\n\n", 1)[0]
    assert re.findall(r"^ +0 +\S", codes, re.M), codes  # one code per line, 0 first
    type_names = re.findall(r"<(?:bool|str|int|float|path|list\[\w+\]|\w+ range)>", text)
    assert type_names == [], text  # no <bool>, <list[str]>, <path>
    assert not re.search(r"\{[A-Z]+\}", text)  # arguments are LOG, not {LOG}


def test_help_shows_defaults_markup_would_eat():
    text = runner.invoke(app, ["simulate", "--help"]).stdout
    assert "[default: logs/<config name>/]" in text
    text = runner.invoke(app, ["trim", "--help"]).stdout
    assert "[default: 0.3]" in text and "[default: 0.5]" in text  # --max-speed, --max-spike


def test_shell_completion_is_on_and_completes():
    import os
    import subprocess
    import sys

    text = runner.invoke(app, ["--help"]).stdout
    assert "--install-completion" in text and "--show-completion" in text
    env = dict(os.environ, _QUADTUNE_COMPLETE="complete_bash")
    env.update(COMP_WORDS="quadtune trim x --max-sp", COMP_CWORD="3")
    out = subprocess.run(
        [sys.executable, "-m", "quadtune.cli"],
        env=env,
        capture_output=True,
        text=True,
        timeout=scaled_s(60.0),
    )
    assert out.returncode == 0 and out.stdout.split() == ["--max-speed", "--max-spike"]


def test_piped_text_is_not_wrapped_at_80_columns(ulog_samples):
    res = runner.invoke(
        app, ["trim", str(ulog_samples / "px4v1.16_real_quad_offboard_hover_gps_interference.ulg")]
    )
    assert res.exit_code == 0
    lines = res.stdout.splitlines()
    cands = [ln for ln in lines if ln.startswith("  candidate ")]
    assert len(cands) == 4 and all("ended by" in ln for ln in cands)  # one line each
    assert max(len(ln) for ln in lines) > 100


def _modules_after(argv: list[str]) -> set[str]:
    """The modules loaded by ``quadtune ARGV`` in a fresh interpreter."""
    import subprocess
    import sys

    code = (
        "import sys\nfrom quadtune.cli import main\n"
        f"sys.argv = ['quadtune', *{argv!r}]\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "print(' '.join(sorted(sys.modules)), file=sys.stderr)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=scaled_s(60.0)
    )
    assert out.returncode == 0, out.stderr
    return set(out.stderr.split())


HEAVY = {"numpy", "scipy", "numba", "pandas", "matplotlib", "pyulog", "pymavlink", "dask", "rich"}


def test_help_imports_no_command_and_no_heavy_library():
    loaded = _modules_after(["--help"])
    assert not HEAVY & {m.split(".")[0] for m in loaded}
    ours = {m for m in loaded if m.split(".")[0] == "quadtune"}
    light = {"quadtune.cli.app", "quadtune.cli.progress", "quadtune.core.errors", "quadtune.fileio"}
    light |= {"quadtune.sim.jitcache", "quadtune", "quadtune.cli", "quadtune.core", "quadtune.sim"}
    assert ours <= light, ours - light


def test_a_command_loads_its_own_module_alone():
    loaded = _modules_after(["upload", "--help"])
    commands = {m for m in loaded if m.startswith("quadtune.cli.")}
    assert commands == {"quadtune.cli.app", "quadtune.cli.options", "quadtune.cli.progress",
                        "quadtune.cli.upload"}  # fmt: skip


def test_the_command_list_is_the_cli_modules():
    from pathlib import Path

    from quadtune.cli.app import COMMANDS

    shared = {"__init__", "__main__", "app", "options", "progress"}
    package = Path(__file__).resolve().parents[2] / "quadtune" / "cli"
    modules = {p.stem for p in package.glob("*.py")} - shared
    assert sorted(modules) == sorted(COMMANDS)


@pytest.mark.parametrize("command", COMMANDS)
def test_the_command_list_shows_what_the_loaded_command_says(command):
    from quadtune.cli.app import _listed, _load

    assert _listed(command).get_short_help_str(80) == _load(command).get_short_help_str(80)
    assert _listed(command).help == _load(command).help
