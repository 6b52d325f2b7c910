"""The code stays linted, formatted and type-checked: ruff and mypy as tests."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True)


@pytest.mark.skipif(shutil.which("ruff") is None, reason="ruff is in the test extras")
def test_ruff_lint_and_format() -> None:
    lint = _run("ruff", "check", "quadtune", "tests", "benchmarks")
    assert lint.returncode == 0, lint.stdout + lint.stderr
    fmt = _run("ruff", "format", "--check", "quadtune", "tests", "benchmarks")
    assert fmt.returncode == 0, fmt.stdout + fmt.stderr


def test_mypy_on_the_package() -> None:
    pytest.importorskip("mypy")
    out = _run("mypy")  # files and strictness from [tool.mypy] in pyproject.toml
    assert out.returncode == 0, out.stdout + out.stderr
