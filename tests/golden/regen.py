"""Regenerate the analyze golden text files: ``python tests/golden/regen.py``.

Runs from the repository root with the sample logs given by their relative path, so the text
holds no machine-specific path. Review the diff before committing.
"""

from __future__ import annotations

import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
LOGS = (
    "px4v1.16_real_quad_offboard_hover_gps_interference",
    "px4v1.8dev_sitl_quad_posctl_hover_old_actuator_controls",
)


def main() -> None:
    os.chdir(REPO)
    from quadtune.commands.analyze import analyze_log
    from quadtune.render.analyze import render_text

    for stem in LOGS:
        rel = Path("tests") / "data" / "ulog-samples" / f"{stem}.ulg"
        out = REPO / "tests" / "golden" / f"analyze_{stem}.txt"
        out.write_text(render_text(analyze_log(rel), width=100))
        print(f"wrote {out.relative_to(REPO)}")


if __name__ == "__main__":
    main()
