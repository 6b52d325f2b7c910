"""Benchmark the input guards: how long a refusal takes against a normal load, as ratios.

Run: ``python benchmarks/bench_guards.py [--repeat N]``.

The tests check that an alias bomb (9**10 values if expanded) and a formula whose constant parts
overflow are refused, and only guard against a hang; how fast the refusals are is measured here,
each against its baseline in the same run on the same machine:

- ``alias bomb``: ``load_config`` refusing the bomb, against ``load_config`` of the bundled
  ``thesis_circle.yaml`` (a normal config);
- ``formula overflow``: ``Curve`` refusing ``1e400 ** 2 * x - 1``, against ``Curve`` of a circle.

Target: each refusal within 10 times its baseline (the guards count values and fold constants
before any expansion or evaluation).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _best_s(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def _refused(fn: Callable[[], object]) -> Callable[[], None]:
    from quadtune.core.errors import ConfigError

    def run() -> None:
        try:
            fn()
        except ConfigError:
            return
        raise SystemExit("error: the guard let the input through")

    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    from quadtune.config import load_config
    from quadtune.core.trajectory import Curve

    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 10)]
    with tempfile.TemporaryDirectory() as tmp:
        bomb = Path(tmp) / "bomb.yaml"
        bomb.write_text("\n".join(lines) + "\n")
        normal = REPO / "configs" / "thesis_circle.yaml"
        bounds = (-3.0, 3.0, -3.0, 3.0)
        rows = [
            (
                "alias bomb",
                _best_s(_refused(lambda: load_config(bomb)), args.repeat),
                _best_s(lambda: load_config(normal), args.repeat),
            ),
            (
                "formula overflow",
                _best_s(_refused(lambda: Curve("1e400 ** 2 * x - 1", bounds)), args.repeat),
                _best_s(lambda: Curve("(x + 0.65)**2 + (y - 0.6)**2 - 0.16", bounds), args.repeat),
            ),
        ]
    for name, refused, baseline in rows:
        ratio = refused / baseline
        verdict = "ok" if ratio <= 10 else "SLOW"
        print(
            f"{name:<17} refused in {refused * 1e3:8.2f} ms, baseline {baseline * 1e3:8.2f} ms:"
            f" ratio {ratio:6.2f} (target <= 10) {verdict}"
        )
    print(f"median ratio {statistics.median(r / b for _, r, b in rows):.2f}")


if __name__ == "__main__":
    main()
