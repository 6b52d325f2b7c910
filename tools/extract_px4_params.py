"""Regenerate quadtune/px4/px4_params.json from a PX4 build's parameter metadata.

    python tools/extract_px4_params.py PX4_SITL_TARBALL_OR_parameters.json[.xz] "PX4 VERSION"

Keeps, per parameter: type (REAL32/INT32), default, min, max (from the enum's values when PX4
gives values but no range) and unit; one line per parameter, sorted by name.
"""

from __future__ import annotations

import json
import lzma
import sys
import tarfile
from pathlib import Path

OUT = Path(__file__).resolve().parents[1] / "quadtune" / "px4" / "px4_params.json"
MEMBER = "px4/etc/extras/parameters.json.xz"
TYPES = {"Float": "REAL32", "Int32": "INT32"}


def read_metadata(src: Path) -> dict:
    if src.name.endswith((".tar.xz", ".tar")):
        with tarfile.open(src) as tar:
            f = tar.extractfile(MEMBER)
            assert f is not None, f"{src}: no {MEMBER}"
            return json.loads(lzma.decompress(f.read()))
    raw = src.read_bytes()
    return json.loads(lzma.decompress(raw) if src.suffix == ".xz" else raw)


def entry(p: dict) -> list:
    lo, hi = p.get("min"), p.get("max")
    values = [int(v["value"]) for v in p.get("values", [])]
    if values and lo is None and hi is None:
        lo, hi = min(values), max(values)
    return [TYPES.get(p["type"], p["type"]), p.get("default"), lo, hi, p.get("units", "")]


def main(src: str, version: str) -> None:
    meta = read_metadata(Path(src))
    params = sorted(meta["parameters"], key=lambda p: p["name"])
    lines = [f"{json.dumps(p['name'])}:{json.dumps(entry(p))}" for p in params]
    head = {"source": version, "fields": ["type", "default", "min", "max", "unit"]}
    body = ",\n".join(lines)
    OUT.write_text(json.dumps(head)[:-1] + ',"parameters":{\n' + body + "\n}}\n")
    print(f"{OUT}: {len(lines)} parameters from {version}")


if __name__ == "__main__":
    main(*sys.argv[1:3])
