"""Counters for limits that break the guaranteed transient: how often and how long each was hit.

One control step's bookkeeping is :func:`limit_step`, plain float code that the simulator also
compiles; :class:`LimitCounter` holds the result between steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


def limit_step(
    steps: float,
    time_s: float,
    episodes: float,
    first_t_s: float,
    last_t_s: float,
    was_active: bool,
    active: bool,
    t_s: float,
    dt_s: float,
) -> tuple[float, float, float, float, float]:
    """(steps, time_s, episodes, first_t_s, last_t_s) after one control step of dt_s (s) at t_s.

    ``first_t_s`` is NaN until the limit is first active.
    """
    if active:
        steps += 1.0
        time_s += dt_s
        if not was_active:
            episodes += 1.0
        if math.isnan(first_t_s):
            first_t_s = t_s
        last_t_s = t_s
    return steps, time_s, episodes, first_t_s, last_t_s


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
        first = math.nan if self.first_t_s is None else self.first_t_s
        last = math.nan if self.last_t_s is None else self.last_t_s
        steps, self.time_s, episodes, first, last = limit_step(
            self.steps, self.time_s, self.episodes, first, last, self.active, active, t_s, dt_s
        )
        self.steps, self.episodes = int(steps), int(episodes)
        self.first_t_s = None if math.isnan(first) else first
        self.last_t_s = None if math.isnan(last) else last
        self.active = active

    @classmethod
    def from_values(
        cls, name: str, steps: float, time_s: float, episodes: float, first: float, last: float
    ) -> LimitCounter:
        """A counter from :func:`limit_step`'s values (NaN times: never active)."""
        return cls(
            name,
            int(steps),
            time_s,
            int(episodes),
            None if math.isnan(first) else first,
            None if math.isnan(last) else last,
        )

    def as_dict(self) -> dict[str, float | int | None]:
        return {
            "steps": self.steps,
            "time_s": round(self.time_s, 9),
            "episodes": self.episodes,
            "first_t_s": self.first_t_s,
            "last_t_s": self.last_t_s,
        }
