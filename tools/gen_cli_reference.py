"""Regenerate docs/reference/cli.md from the command line itself (the typer app's click group).

    python tools/gen_cli_reference.py          # write docs/reference/cli.md
    python tools/gen_cli_reference.py --check  # exit 1 when the checked-in page is stale

Every command's usage, description, arguments, options (as ``--help`` shows them: names,
metavar, help, default) and exit codes (parsed from the ``Exit codes:`` block of its help).
Nothing here is kept by hand: a new command or option appears when the page is regenerated,
and tests/integration/test_docs.py fails while the checked-in page differs from it.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "reference" / "cli.md"
WIDTH = 100  # the app's max_content_width: help text as a wide terminal shows it


def _cell(text: str) -> str:
    """Text for one markdown table cell: one line, pipes and angle brackets escaped."""
    text = " ".join(text.split())
    return text.replace("|", "\\|").replace("<", "&lt;").replace(">", "&gt;")


def split_help(help_text: str) -> tuple[str, list[tuple[str, str]]]:
    """The description and the exit codes ``[(code, meaning)]`` of one command's help."""
    head, sep, tail = help_text.partition("Exit codes:")
    codes: list[list[str]] = []
    for line in tail.splitlines() if sep else []:
        m = re.match(r"^\s{1,4}(\d+)\s+(.*)$", line)
        if m:
            codes.append([m.group(1), m.group(2)])
        elif line.strip() and codes:
            codes[-1][1] += " " + line.strip()
    out: list[tuple[str, str]] = []
    for code, text in codes:  # "9 link error;  10 no heartbeat" is two codes on one line
        parts = re.split(r";\s{2,}(\d+)\s+", text)
        out.append((code, parts[0].strip()))
        out.extend((parts[i], parts[i + 1].strip()) for i in range(1, len(parts) - 1, 2))
    return head, out


def _code(text: str) -> str:
    """Text for a code span in a table cell: one line, pipes escaped (the rest is literal)."""
    return " ".join(text.split()).replace("|", "\\|")


def help_text(args: list[str]) -> str:
    """``quadtune ARGS --help`` as the command line prints it (through the app's own group)."""
    from typer.testing import CliRunner

    from quadtune.cli import app

    res = CliRunner().invoke(app, [*args, "--help"], env={"COLUMNS": str(WIDTH)})
    if res.exit_code != 0:
        raise SystemExit(f"quadtune {' '.join(args)} --help exited {res.exit_code}")
    return res.output


def parse_help(text: str) -> dict[str, Any]:
    """``--help`` output split into usage, description and its definition-list sections."""
    lines = text.splitlines()
    usage = lines[0].strip()
    description: list[str] = []
    sections: dict[str, list[list[str]]] = {}
    current: list[list[str]] | None = None
    for line in lines[1:]:
        if line and not line.startswith(" ") and line.endswith(":"):
            current = sections.setdefault(line[:-1], [])
        elif current is None:
            description.append(line[2:])
        elif re.match(r"^  \S", line):
            name, _, rest = line[2:].partition("  ")
            current.append([name.strip(), rest.strip()])
        elif line.strip() and current:
            current[-1][1] = (current[-1][1] + " " + line.strip()).strip()
    return {"usage": usage, "description": "\n".join(description), "sections": sections}


def _paragraphs(text: str) -> str:
    """Help prose as markdown paragraphs: wrapped lines joined, brackets escaped."""
    paras = [" ".join(p.split()) for p in re.split(r"\n\s*\n", text) if p.strip()]
    return "\n\n".join(paras).replace("<", "&lt;").replace(">", "&gt;")


def _tables(sections: dict[str, list[list[str]]], skip: tuple[str, ...] = ()) -> list[str]:
    lines: list[str] = []
    for title, entries in sections.items():
        if title in skip:
            continue
        lines += [f"**{title}**", "", f"| {title.lower().rstrip('s')} | help |", "|---|---|"]
        lines += [f"| `{_code(name)}` | {_cell(text)} |" for name, text in entries]
        lines.append("")
    return lines


def _command(name: str) -> list[str]:
    doc = parse_help(help_text([name]))
    description, codes = split_help(doc["description"])
    lines = [f"## `quadtune {name}`", "", _paragraphs(description), ""]
    lines += [f"What it does, with examples: [the {name} page](../commands/{name}.md).", ""]
    lines += ["```text", doc["usage"], "```", ""]
    lines += _tables(doc["sections"])
    if codes:
        lines += ["**Exit codes**", "", "| code | meaning |", "|---|---|"]
        lines += [f"| {code} | {_cell(text)} |" for code, text in codes]
        lines.append("")
    return lines


def render() -> str:
    """The whole page, from ``quadtune.cli.app``."""
    import click
    import typer.main

    from quadtune.cli import app

    group = typer.main.get_command(app)
    names = group.list_commands(click.Context(group))  # type: ignore[attr-defined]
    top = parse_help(help_text([]))
    lines = [
        "# CLI reference",
        "",
        "<!-- Generated by tools/gen_cli_reference.py from the typer app; do not edit. -->",
        "",
        "Every command, argument, option and exit code, as `quadtune COMMAND --help` shows",
        "them. Every error is one `error: ...` line on stderr; the exit codes of all commands",
        "together are on [the commands page](../commands/index.md#exit-codes).",
        "",
        "```text",
        top["usage"],
        "```",
        "",
        _paragraphs(top["description"]),
        "",
    ]
    lines += _tables(top["sections"], skip=("Commands",))
    lines += ["**Commands**", "", "| command | what it does |", "|---|---|"]
    for name in names:
        short = group.get_command(click.Context(group), name).get_short_help_str(limit=500)  # type: ignore[attr-defined]
        lines.append(f"| [`{name}`](#quadtune-{name}) | {_cell(short)} |")
    lines.append("")
    for name in names:
        lines += _command(name)
    return "\n".join(lines).rstrip() + "\n"


def main(argv: list[str]) -> int:
    text = render()
    if "--check" in argv:
        if not OUT.is_file() or OUT.read_text(encoding="utf-8") != text:
            print(f"{OUT.relative_to(ROOT)} is stale: run python tools/gen_cli_reference.py")
            return 1
        return 0
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(text, encoding="utf-8")
    print(f"wrote {OUT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main(sys.argv[1:]))
