"""``quadtune sitl`` as JSON and terminal lines (returned, never printed here)."""

from __future__ import annotations

import dataclasses
from typing import Any

from quadtune.commands.sitl import SitlResult

__all__ = ["sitl_json", "summary_line"]


def sitl_json(res: SitlResult) -> dict[str, Any]:
    """The ``quadtune sitl --json`` document (see docs/commands/sitl.md)."""
    return {
        "ulog": str(res.ulog_path),
        "stop_reason": res.stop_reason,
        "diverged": res.diverged,
        "sim_s": round(res.sim_s, 4),
        "wall_s": round(res.wall_s, 4),
        "speed": res.speed,
        "speed_achieved": round(res.speed_achieved, 4),
        "events": [{"t_s": round(e.t_s, 4), "text": e.text, "level": e.level} for e in res.events],
        "param_changes": [dataclasses.asdict(c) for c in res.param_changes],
        "links": res.links,
        "setpoint_streams": [dataclasses.asdict(st) for st in res.setpoint_streams],
        "exit_code": res.exit_code,
    }


def summary_line(res: SitlResult) -> str:
    """One line: why and when it stopped, how fast it ran, where the ULog is."""
    return (
        f"stopped ({res.stop_reason}) at t={res.sim_s:.3f} s after {res.wall_s:.1f} s wall "
        f"({res.speed_achieved:.2f}x); wrote {res.ulog_path}"
    )
