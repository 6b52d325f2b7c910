"""Counters for limits that break the guaranteed transient: how often and how long each was hit."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class LimitCounter:
    """Control steps and seconds a limit was active, and how many separate episodes."""

    name: str
    steps: int = 0
    time_s: float = 0.0
    episodes: int = 0
    first_t_s: float | None = None
    last_t_s: float | None = None
    active: bool = field(default=False, repr=False)  # active at the last recorded step

    def record(self, active: bool, t_s: float, dt_s: float) -> None:
        """Record one control step of length dt_s at time t_s."""
        if active:
            self.steps += 1
            self.time_s += dt_s
            if not self.active:
                self.episodes += 1
            if self.first_t_s is None:
                self.first_t_s = t_s
            self.last_t_s = t_s
        self.active = active

    def as_dict(self) -> dict[str, float | int | None]:
        return {
            "steps": self.steps,
            "time_s": round(self.time_s, 9),
            "episodes": self.episodes,
            "first_t_s": self.first_t_s,
            "last_t_s": self.last_t_s,
        }
