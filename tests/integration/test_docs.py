"""The public face: every command has help and is documented; every metric key is defined."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from quadtune.cli import app

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")
runner = CliRunner()


def _commands() -> list[str]:
    """The subcommands as the app defines them (not a list kept by hand)."""
    import typer.main

    group = typer.main.get_command(app)
    return sorted(group.commands)  # type: ignore[attr-defined]


COMMANDS = _commands()


def test_the_command_list_comes_from_the_app() -> None:
    assert {"simulate", "trim", "analyze", "upload"} <= set(COMMANDS)


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_help_and_a_readme_section(command: str) -> None:
    res = runner.invoke(app, [command, "--help"])
    assert res.exit_code == 0
    assert len(res.output.strip()) > 100
    assert f"quadtune {command}" in README


def test_readme_quick_start_makes_a_venv_then_two_commands_and_ci_runs_the_last() -> None:
    quick = README.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```bash\n(.*?)\n```", quick, flags=re.S)
    assert len(blocks) == 3 and all("\n" not in b for b in blocks)
    assert blocks[0].startswith("python3 -m venv .venv")
    assert "quadtune simulate configs/thesis_circle.yaml" in blocks[1]
    assert blocks[2] in (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()


def test_files_the_readme_examples_leave_behind_are_ignored(tmp_path) -> None:
    import subprocess

    names = ["logs/x/a.ulg", "report/a.png", "report.html", "before_after.png"]
    names += ["hover_trimmed.yaml", "configs/hover.yaml.20261215T211234Z.bak"]
    names += ["configs/thesis_circle.yaml.backup-20261215T211234Z.params", "planned.params"]
    out = subprocess.run(
        ["git", "check-ignore", "--no-index", *names],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    assert sorted(out.stdout.split()) == sorted(names)


def test_every_metrics_json_key_is_defined_in_the_readme(tmp_path) -> None:
    res = runner.invoke(
        app,
        [
            "simulate",
            str(ROOT / "configs" / "thesis_circle.yaml"),
            "--out",
            str(tmp_path),
            "--json",
            "--no-plots",
            "--set",
            "simulation.duration_s=2",
        ],
    )
    assert res.exit_code == 0, res.output
    metrics = json.loads(res.stdout)
    metrics_section = README.split("## Metrics", 1)[1].split("\n## ", 1)[0]
    undocumented = [k for k in metrics if f"`{k}" not in metrics_section]
    assert undocumented == []


def test_every_config_section_and_key_is_in_the_readme() -> None:
    import dataclasses

    from quadtune.core.params import Scenario

    config_section = README.split("## Configuration", 1)[1].split("\n## ", 1)[0]
    missing = []
    for f in dataclasses.fields(Scenario):
        section = getattr(Scenario(), f.name)
        if f"`{f.name}`" not in config_section:
            missing.append(f.name)
        for g in dataclasses.fields(section):
            if f"`{g.name}`" not in config_section:
                missing.append(f"{f.name}.{g.name}")
    assert missing == []


def test_every_design_json_key_is_defined_in_the_readme() -> None:
    res = runner.invoke(app, ["design", str(ROOT / "configs" / "thesis_circle.yaml"), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    section = README.split("## `quadtune design`", 1)[1].split("\n## ", 1)[0]
    keys = set(doc) | set(doc["predicted"]) | set(doc["regions"][0]) | set(doc["controller"])
    keys |= set(doc["regions"][0]["budgets"]) | set(doc["regions"][0]["budgets"]["tilt"])
    keys |= set(doc["pole_limits_1_s"])
    undocumented = sorted(k for k in keys if f"`{k}" not in section)
    assert undocumented == []


def test_control_law_references_point_at_existing_sections() -> None:
    doc = (ROOT / "docs" / "control-law.md").read_text(encoding="utf-8")
    sections = {int(n) for n in re.findall(r"^## (\d+)\. ", doc, flags=re.M)}
    assert sections == set(range(1, 10))
    texts = [README] + [p.read_text(encoding="utf-8") for p in (ROOT / "quadtune").rglob("*.py")]
    refs = {int(n) for t in texts for n in re.findall(r"control-law\.md section (\d+)", t)}
    assert refs and refs <= sections
    assert not any("design section" in t for t in texts)
