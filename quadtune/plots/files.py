"""Figures to PNG bytes and files (atomic writes: never half a PNG on disk)."""

from __future__ import annotations

import io
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from quadtune.fileio import atomic_write_bytes

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["png_bytes", "pngs", "write_pngs"]


def png_bytes(fig: Figure, dpi: int = 110) -> bytes:
    """The figure as a PNG image."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def pngs(figures: Mapping[str, Figure]) -> dict[str, bytes]:
    """Every figure as PNG bytes, by name."""
    return {name: png_bytes(fig) for name, fig in figures.items()}


def write_pngs(images: Mapping[str, bytes], out_dir: Path) -> list[Path]:
    """Save each PNG as ``<out_dir>/<name>.png``; returns the paths."""
    paths = []
    for name, data in images.items():
        p = Path(out_dir) / f"{name}.png"
        p.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(p, data)
        paths.append(p)
    return paths
