"""The promise every command keeps for any input, as one checker (docs/concepts/reliability.md).

- the exit code is a documented one;
- stderr is only ``note:`` and ``warning:`` lines, then on failure exactly one ``error:``
  line, last; no traceback, no Python warning that escaped (``warning: internal:``);
- an error line says what is wrong, not which Python exception was raised;
- on success with ``--json``, stdout is strict JSON (no NaN or Infinity).

How long a case took is not part of the promise checked here: a hang is caught by the
load-scaled per-case limit (helpers/cli_child.py), speed is measured in benchmarks/.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

#: Exit codes of docs/commands/: 0 ok, 1 generic/cancelled, 2 config, 3-7 logs, 8 diverged.
DOCUMENTED = frozenset(range(0, 12))
_EXCEPTION_NAME = re.compile(
    r"\b[A-Z]\w*(Error|Exception)\b|Errno|Traceback|\bwarnings?\.warn|RuntimeWarning"
)
_ALLOWED_LINE = re.compile(r"^(note: |warning: |error: )")


def _no_nan(text: str) -> Any:
    def refuse(name: str) -> Any:
        raise ValueError(f"non-finite JSON number {name}")

    return json.loads(text, parse_constant=refuse)


def problems(res: dict[str, Any], json_out: bool) -> list[str]:
    """What the result breaks of the promise (empty when it keeps it)."""
    out: list[str] = []
    if res["traceback"] is not None:
        return [f"escaped: {res['traceback'][-1500:]}"]
    code = res["exit_code"]
    if code not in DOCUMENTED:
        out.append(f"exit code {code} is not documented")
    lines = [ln for ln in res["stderr"].splitlines() if ln.strip()]
    stray = [ln for ln in lines if not _ALLOWED_LINE.match(ln)]
    if stray:
        out.append(f"stray stderr lines: {stray[:3]}")
    if any(ln.startswith("warning: internal:") for ln in lines):
        out.append(f"a Python warning escaped: {[ln for ln in lines if 'internal:' in ln][:2]}")
    errors = [ln for ln in lines if ln.startswith("error: ")]
    if code not in (0, None):
        if len(errors) != 1 or not lines or not lines[-1].startswith("error: "):
            out.append(f"exit {code} needs exactly one error line, last: {lines[-3:]}")
    elif errors:
        out.append(f"exit 0 with an error line: {errors}")
    for ln in errors:
        if _EXCEPTION_NAME.search(ln):
            out.append(f"error line names a Python exception: {ln[:300]}")
        if len(ln) > 2000:
            out.append(f"error line of {len(ln)} characters")
    if json_out and code in (0, 5) and res["stdout"].strip():
        try:
            _no_nan(res["stdout"])
        except ValueError as exc:
            out.append(f"stdout is not strict JSON: {exc}")
    return out


def digests(paths: Iterable[Path]) -> dict[str, str | None]:
    """sha256 of each file (None when absent): what a failed command must leave unchanged."""
    out: dict[str, str | None] = {}
    for p in paths:
        p = Path(p)
        out[str(p)] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else None
    return out


def tree(root: Path) -> dict[str, str | None]:
    """Digests of every file under ``root``."""
    return digests(sorted(p for p in Path(root).rglob("*") if p.is_file()))
