"""The public face: every command has help and a docs page; every metric and JSON key is defined.

The manual is the mkdocs site in docs/ (``mkdocs build --strict`` is a step of .ci/run); the
README is its front door. The CLI reference and the JSON schemas are generated, and checked in.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from quadtune.cli import app

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
README = (ROOT / "README.md").read_text(encoding="utf-8")
runner = CliRunner()


def _doc(page: str) -> str:
    return (DOCS / page).read_text(encoding="utf-8")


def _section(page: str, heading: str) -> str:
    """One ``## heading`` section of a docs page, up to the next ``## ``."""
    return _doc(page).split(f"\n## {heading}", 1)[1].split("\n## ", 1)[0]


def _tool(name: str):  # type: ignore[no-untyped-def]
    """A script of tools/ as a module (tools/ is not a package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _commands() -> list[str]:
    """The subcommands as the app defines them (not a list kept by hand)."""
    import typer.main

    group = typer.main.get_command(app)
    return sorted(group.commands)  # type: ignore[attr-defined]


COMMANDS = _commands()


def test_the_command_list_comes_from_the_app() -> None:
    assert {"simulate", "trim", "analyze", "upload"} <= set(COMMANDS)


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_help_a_docs_page_and_a_readme_link(command: str) -> None:
    res = runner.invoke(app, [command, "--help"])
    assert res.exit_code == 0
    assert len(res.output.strip()) > 100
    page = DOCS / "commands" / f"{command}.md"
    assert _doc(f"commands/{command}.md").startswith(f"# `quadtune {command}`"), page
    assert f"[`quadtune {command}`](docs/commands/{command}.md)" in README
    assert f"commands/{command}.md" in (ROOT / "mkdocs.yml").read_text(encoding="utf-8")


def test_the_readme_is_a_front_door_of_at_most_250_lines() -> None:
    assert len(README.splitlines()) <= 250


def test_the_cli_reference_is_generated_from_the_app() -> None:
    gen = _tool("gen_cli_reference")
    page = DOCS / "reference" / "cli.md"
    assert page.read_text(encoding="utf-8") == gen.render(), (
        "docs/reference/cli.md is stale: run python tools/gen_cli_reference.py"
    )
    for command in COMMANDS:
        assert f"## `quadtune {command}`" in gen.render()


def test_the_json_schemas_are_generated_from_the_result_dataclasses() -> None:
    gen = _tool("gen_schemas")
    files = gen.render_all()
    checked_in = {p.name: p.read_text(encoding="utf-8") for p in (DOCS / "schemas").glob("*.json")}
    assert checked_in == files, "docs/schemas is stale: run python tools/gen_schemas.py"
    for name, text in files.items():
        doc = json.loads(text)
        assert doc["$schema"].startswith("https://json-schema.org/") and doc["properties"], name
        assert f"(../schemas/{name})" in _doc("reference/schemas.md"), name


def test_the_module_index_is_generated_from_the_tree_and_the_contracts() -> None:
    gen = _tool("gen_module_index")
    assert _doc("reference/modules.md") == gen.render(), (
        "docs/reference/modules.md is stale: run python tools/gen_module_index.py"
    )


def test_the_architecture_page_follows_the_package_tree() -> None:
    """Every package and top-level module is named on the page; every path named exists."""
    page = _doc("architecture.md")
    pkg = ROOT / "quadtune"
    units = [f"quadtune/{p.name}/" for p in pkg.iterdir() if (p / "__init__.py").is_file()]
    units += [f"quadtune/{p.name}" for p in pkg.glob("*.py") if p.name != "__init__.py"]
    assert [u for u in units if f"`{u}`" not in page] == []
    named = re.findall(r"`(quadtune/[\w/.]+)`", page) + re.findall(r"`(tests/[\w/.]+)`", page)
    assert named and [n for n in named if not (ROOT / n).exists()] == []
    layers = re.findall(r"`(quadtune(?:\.\w+)+)`", page)
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    layer_contract = pyproject.split("[[tool.importlinter.contracts]]")[1]
    in_contract = set(re.findall(r"quadtune(?:\.\w+)+", layer_contract))
    assert in_contract and in_contract <= set(layers)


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


def test_every_metrics_json_key_is_defined_on_the_simulate_page(tmp_path) -> None:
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
    metrics_section = _section("commands/simulate.md", "Metrics")
    undocumented = [k for k in metrics if f"`{k}" not in metrics_section]
    assert undocumented == []


def test_every_config_section_and_key_is_on_the_configuration_page() -> None:
    import dataclasses

    from quadtune.core.params import Scenario

    config_section = _doc("concepts/configuration.md")
    missing = []
    for f in dataclasses.fields(Scenario):
        section = getattr(Scenario(), f.name)
        if f"`{f.name}`" not in config_section:
            missing.append(f.name)
        for g in dataclasses.fields(section):
            if f"`{g.name}`" not in config_section:
                missing.append(f"{f.name}.{g.name}")
    assert missing == []


def test_every_design_json_key_is_defined_on_the_design_page() -> None:
    res = runner.invoke(app, ["design", str(ROOT / "configs" / "thesis_circle.yaml"), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    section = _doc("commands/design.md")
    keys = set(doc) | set(doc["predicted"]) | set(doc["regions"][0]) | set(doc["controller"])
    keys |= set(doc["regions"][0]["budgets"]) | set(doc["regions"][0]["budgets"]["tilt"])
    keys |= set(doc["pole_limits_1_s"])
    undocumented = sorted(k for k in keys if f"`{k}" not in section)
    assert undocumented == []


def test_control_law_references_point_at_existing_sections() -> None:
    doc = (ROOT / "docs" / "control-law.md").read_text(encoding="utf-8")
    sections = {int(n) for n in re.findall(r"^## (\d+)\. ", doc, flags=re.M)}
    assert sections == set(range(1, 10))
    texts = [README] + [p.read_text(encoding="utf-8") for p in DOCS.rglob("*.md")]
    texts += [p.read_text(encoding="utf-8") for p in (ROOT / "quadtune").rglob("*.py")]
    refs = {int(n) for t in texts for n in re.findall(r"control-law\.md section (\d+)", t)}
    assert refs and refs <= sections
    assert not any("design section" in t for t in texts)
