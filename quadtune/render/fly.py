"""``fly`` results as JSON (schema ``quadtune.fly/1``) and as terminal text."""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

from quadtune.commands.fly import FlyResult

SCHEMA = "quadtune.fly/1"


def _clean(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    return v


def fly_json(r: FlyResult) -> dict[str, Any]:
    """The one JSON document ``fly --json`` prints."""
    d = asdict(r)
    d["param_changes"] = [asdict(c) for c in r.param_changes]
    d["events"] = [{"t_s": t, "text": text} for t, text in r.events]
    return {"schema": SCHEMA, **_clean(d)}


def fly_text(r: FlyResult) -> list[str]:
    """The summary lines printed at the end (events are printed as they happen)."""
    lines = [
        f"stop: {r.stop_reason} at {r.stop_t_s:.3f} s ({r.stop_detail}); exit code {r.exit_code}",
        f"engaged {r.engaged_s:.2f} s ({r.baseline}); hover thrust {r.hover_thrust:.3f} "
        f"from {r.hover_thrust_source}",
    ]
    if r.setpoint_rate_hz is not None:
        lines.append(
            f"setpoints {r.setpoint_rate_hz:.1f} Hz, position samples {r.position_rate_hz:.1f} Hz"
            + (f", latency p99 {r.latency_ms['p99']:.3f} ms" if r.latency_ms else "")
        )
    if r.hover_thrust_estimate is not None:
        lines.append(f"in-flight hover thrust estimate {r.hover_thrust_estimate:.3f}")
    for c in r.param_changes:
        what = "accepted" if c.accepted else f"refused ({c.reason})"
        lines.append(f"parameter {c.name} {c.old:g} -> {c.new:g} at {c.t_s:.3f} s: {what}")
    if r.ulog_path:
        lines.append(f"log: {r.ulog_path}")
    return lines
