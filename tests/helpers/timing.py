"""The one place test timeouts come from: a base time on an idle machine, scaled with load.

A timeout here is how long a test waits for something the protocol promises will happen (a
reply, a boot, an engagement); it is never asserted as a bound on how fast it happened. The
scale is ``QUADTUNE_TEST_TIME_SCALE`` when set, else the 1-minute load average per core (at
least 1), so a test on a starved machine waits longer instead of failing.
"""

from __future__ import annotations

import contextlib
import os
import signal
from collections.abc import Iterator


def scale() -> float:
    """How much slower than an idle machine this one is now (>= 1)."""
    env = os.environ.get("QUADTUNE_TEST_TIME_SCALE")
    if env:
        try:
            return max(1.0, float(env))
        except ValueError:
            pass
    try:
        load = os.getloadavg()[0]
    except OSError:  # no load average on this platform
        return 1.0
    return max(1.0, load / (os.cpu_count() or 1))


def scaled_s(idle_s: float) -> float:
    """A wait of ``idle_s`` on an idle machine (the value the test chose), stretched by
    :func:`scale`: the same on an idle machine, longer on a starved one."""
    return idle_s * scale()


class Hung(BaseException):
    """A guarded block ran past its (scaled) limit: it hangs, it is not merely slow."""


@contextlib.contextmanager
def hang_guard(idle_s: float) -> Iterator[None]:
    """Fail the block if it has not finished after :func:`scaled_s` ``(idle_s)``.

    For work that would take hours if a guard in the code were missing (an alias bomb, a
    formula whose constant parts explode); not a statement of how fast it normally is, which
    belongs in benchmarks/. Main thread only (SIGALRM).
    """
    limit = scaled_s(idle_s)

    def _ring(signum: int, frame: object) -> None:
        raise Hung(f"still running after {limit:.0f} s (load-scaled): it hangs")

    old = signal.signal(signal.SIGALRM, _ring)
    signal.setitimer(signal.ITIMER_REAL, limit)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
