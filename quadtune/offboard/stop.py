"""How a flight ends: :class:`FlightStop` with a reason, and SIGINT/SIGTERM as a stop."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["FlightStop", "stop_signals"]


class FlightStop(Exception):
    """Raised inside the flight to leave it with a reason (a key of ``FLY_EXIT_CODES``)."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(detail)
        self.reason, self.detail = reason, detail


@contextmanager
def stop_signals(flag: dict[str, str]) -> Iterator[None]:
    """SIGINT/SIGTERM set ``flag['signal']`` instead of raising (main thread only)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, _frame: Any) -> None:
        flag["signal"] = signal.Signals(signum).name

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
