"""Shared pytest fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

#: The shared PX4 sample logs, beside the repository (never copied into it).
ULOG_SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "ulog-samples"


@pytest.fixture(scope="session")
def ulog_samples() -> Path:
    """Directory of the shared PX4 sample logs; skips when it is not available."""
    if not ULOG_SAMPLES.is_dir():
        pytest.skip(f"shared ULog samples not found at {ULOG_SAMPLES}")
    return ULOG_SAMPLES
