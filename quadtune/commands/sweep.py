"""``quadtune sweep``: many simulated flights over a grid and Monte Carlo draws, one table out.

Runs are the grid points (the product of the ``--grid`` axes, last axis fastest) crossed with
the draws: ``run = grid_point * draws + draw``. Draw ``d`` is the same at every grid point
(common random numbers: grid points are compared on the same disturbances), and gives every
``--vary`` key a value and ``simulation.seed`` a fresh seed, all from one generator seeded with
``--seed`` in a fixed order. Every run's scenario goes through the one config validator before
any flies.
"""

from __future__ import annotations

import copy
import itertools
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadtune.config import build_scenario, field_type, parse_yaml, read_yaml, set_value
from quadtune.core.errors import ConfigError
from quadtune.core.params import Scenario
from quadtune.fileio import make_out_dir
from quadtune.resources import scenario_path

SEED_KEY = "simulation.seed"
SEED_MAX = 2**31 - 1
# Metrics a sweep can rank by (lower is better); each is a numeric column of the table.
RANKABLE = (
    "rms_xy_m",
    "max_xy_m",
    "rms_z_m",
    "rms_speed_m_s",
    "settle_time_s",
    "transient_gap_max.F",
    "transient_gap_max.Z",
    "transient_gap_max.V",
)
ID_COLUMNS = ("run", "grid_point", "draw")
N_BEST = 5


@dataclass(frozen=True)
class GridAxis:
    """``--grid key=START:STOP:N`` (or ``log:START:STOP:N``): the values of one key."""

    key: str
    values: tuple[float, ...]


@dataclass(frozen=True)
class Vary:
    """``--vary key=normal(mu,sigma)|uniform(a,b)|choice(a,b,...)``."""

    key: str
    dist: str
    args: tuple[Any, ...]

    def draw(self, rng: np.random.Generator) -> Any:
        """One value from the distribution."""
        if self.dist == "normal":
            return float(rng.normal(self.args[0], self.args[1]))
        if self.dist == "uniform":
            return float(rng.uniform(self.args[0], self.args[1]))
        return self.args[int(rng.integers(len(self.args)))]


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep: a config, base overrides, grid axes, draws and the sweep seed."""

    config: Path
    overrides: tuple[str, ...] = ()
    grid: tuple[GridAxis, ...] = ()
    vary: tuple[Vary, ...] = ()
    draws: int = 1
    seed: int = 0
    metric: str = "rms_xy_m"


@dataclass(frozen=True)
class RunSpec:
    """One run: its index, grid point, draw and the key values it sets."""

    run: int
    grid_point: int
    draw: int
    values: tuple[tuple[str, Any], ...]


@dataclass(frozen=True)
class SweepResult:
    """The results table (one row per run), the summary mapping and the files written."""

    spec: SweepSpec
    table: Any  # pandas.DataFrame
    summary: dict[str, Any]
    files: tuple[Path, ...] = ()


# --- parsing the options ----------------------------------------------------------------


def sweep_spec(
    config: Path | str,
    overrides: Sequence[str] = (),
    grid: Sequence[str] = (),
    vary: Sequence[str] = (),
    draws: int = 1,
    seed: int = 0,
    metric: str = "rms_xy_m",
) -> SweepSpec:
    """The spec from the command line: a scenario (path or bundled name), the ``--grid`` and
    ``--vary`` texts."""
    return SweepSpec(
        config=scenario_path(Path(config)),
        overrides=tuple(overrides),
        grid=tuple(parse_grid(g) for g in grid),
        vary=tuple(parse_vary(v) for v in vary),
        draws=draws,
        seed=seed,
        metric=metric,
    )


def parse_grid(text: str) -> GridAxis:
    """``key.path=START:STOP:N`` (linear) or ``key.path=log:START:STOP:N`` (geometric)."""
    key, sep, rng_text = text.partition("=")
    key = key.strip()
    parts = rng_text.strip().split(":")
    geometric = parts[:1] == ["log"]
    parts = parts[1:] if geometric else parts
    if not sep or not key or len(parts) != 3:
        raise ConfigError(f"--grid {text!r}: expected key.path=START:STOP:N or key.path=log:...")
    try:
        start, stop, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise ConfigError(f"--grid {key}: START, STOP must be numbers, N an integer") from None
    if n < 1 or not (math.isfinite(start) and math.isfinite(stop)):
        raise ConfigError(f"--grid {key}: expected finite START, STOP and N >= 1, got {text!r}")
    if geometric and (start <= 0 or stop <= 0):
        raise ConfigError(f"--grid {key}: log: needs START and STOP > 0")
    values = np.geomspace(start, stop, n) if geometric else np.linspace(start, stop, n)
    return GridAxis(key, tuple(float(v) for v in values))


def parse_vary(text: str) -> Vary:
    """``key.path=normal(mu,sigma)``, ``uniform(a,b)`` or ``choice(a,b,...)``."""
    key, sep, dist_text = text.partition("=")
    key, dist_text = key.strip(), dist_text.strip()
    name, paren, rest = dist_text.partition("(")
    if not sep or not key or not paren or not rest.endswith(")"):
        raise ConfigError(f"--vary {text!r}: expected key.path=normal(mu,sigma)|uniform(a,b)|...")
    try:
        args = tuple(parse_yaml(a, f"--vary {key}") for a in rest[:-1].split(","))
    except ConfigError:
        raise ConfigError(f"--vary {key}: cannot parse the arguments {rest[:-1]!r}") from None
    name = name.strip()
    if name in ("normal", "uniform"):
        if len(args) != 2 or not all(_is_number(a) for a in args):
            raise ConfigError(f"--vary {key}: {name}() takes two numbers, got {rest[:-1]!r}")
        if name == "normal" and args[1] < 0:
            raise ConfigError(f"--vary {key}: normal(mu, sigma) needs sigma >= 0")
        return Vary(key, name, tuple(float(a) for a in args))
    if name == "choice":
        if not args or any(a is None for a in args):
            raise ConfigError(f"--vary {key}: choice() takes one or more values")
        return Vary(key, name, args)
    raise ConfigError(f"--vary {key}: unknown distribution {name!r} (normal, uniform, choice)")


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


# --- the runs ---------------------------------------------------------------------------


def plan_runs(spec: SweepSpec) -> list[RunSpec]:
    """Every run of the sweep, in run order (grid points outer, draws inner)."""
    _check_keys(spec)
    rng = np.random.default_rng(spec.seed)
    monte_carlo = bool(spec.vary) or spec.draws > 1
    draws = []
    for _ in range(spec.draws):
        values = [(v.key, v.draw(rng)) for v in spec.vary]
        if monte_carlo:  # a fresh seed per draw: sensor noise and gusts differ too
            values.append((SEED_KEY, int(rng.integers(0, SEED_MAX))))
        draws.append(values)
    points = list(itertools.product(*[_axis_values(a, spec.config) for a in spec.grid]))
    keys = [a.key for a in spec.grid]
    runs = []
    for g, point in enumerate(points):
        for d, drawn in enumerate(draws):
            run_values = tuple(zip(keys, point, strict=True)) + tuple(drawn)
            runs.append(RunSpec(g * len(draws) + d, g, d, run_values))
    return runs


def _axis_values(axis: GridAxis, source: Path) -> tuple[Any, ...]:
    """The axis's values; whole numbers as integers for an integer key (``simulation.seed``)."""
    if field_type(axis.key, source) is not int:
        return axis.values
    return tuple(int(v) if v.is_integer() else v for v in axis.values)


def _check_keys(spec: SweepSpec) -> None:
    keys = [a.key for a in spec.grid] + [v.key for v in spec.vary]
    for key in keys:
        if keys.count(key) > 1:
            raise ConfigError(f"{key}: swept twice (once per --grid/--vary key)")
    if SEED_KEY in keys and (spec.vary or spec.draws > 1):
        raise ConfigError(f"{SEED_KEY}: drawn per run from --seed in a Monte Carlo sweep")
    if spec.draws < 1:
        raise ConfigError(f"-n {spec.draws}: expected at least 1 draw")
    if spec.metric not in RANKABLE:
        raise ConfigError(f"--metric {spec.metric}: expected one of {', '.join(RANKABLE)}")


def base_mapping(spec: SweepSpec) -> dict[str, Any]:
    """The config's raw mapping with the ``--set`` overrides applied."""
    from quadtune.config import apply_override

    raw = read_yaml(spec.config)
    for item in spec.overrides:
        apply_override(raw, item, spec.config)
    return raw


def build_run(base: Mapping[str, Any], run: RunSpec, source: str) -> Scenario:
    """The validated scenario of one run."""
    raw = copy.deepcopy(dict(base))
    for key, value in run.values:
        set_value(raw, key, value, source)
    return build_scenario(raw, source=source)


def build_runs(spec: SweepSpec) -> tuple[list[RunSpec], list[Scenario]]:
    """The runs and their scenarios, all validated before anything flies."""
    runs = plan_runs(spec)
    base = base_mapping(spec)
    return runs, [build_run(base, r, str(spec.config)) for r in runs]


def run_chunk(scenarios: list[Scenario]) -> list[Any]:
    """One Dask task: the batch engine over a chunk of scenarios, on every core of its host."""
    from quadtune.sim.batch import run_batch

    return list(run_batch(scenarios))


def sweep(
    spec: SweepSpec,
    out_dir: Path | None = None,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    chunk_size: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    before_compile: Callable[[], None] | None = None,
) -> SweepResult:
    """Fly every run, build the table and summary; write them to ``out_dir`` if given.

    Locally (no ``scheduler``) the default is one in-process Dask worker: the batch engine
    already spreads each chunk over every core on threads (its compiled loop releases the GIL),
    so worker processes would only add their start-up and compete for the same cores.
    ``before_compile`` runs first when the runs fly in this process (a cluster's workers
    compile, or load, the engine in their own processes).
    """
    from quadtune.parallel import check_scheduler_url, map_chunks

    if scheduler is not None:
        check_scheduler_url(scheduler)
    elif before_compile is not None:
        before_compile()
    t0 = time.perf_counter()
    runs, scenarios = build_runs(spec)  # every run validated: a bad one leaves no directory
    if out_dir is not None:
        make_out_dir(out_dir, "--out", ConfigError)
    batch = map_chunks(
        run_chunk,
        scenarios,
        scheduler=scheduler,
        workers=workers if workers is not None or scheduler is not None else 1,
        chunk_size=chunk_size,
        progress=progress,
    )
    table = results_table(runs, scenarios, batch)
    summary = summarize(spec, table, time.perf_counter() - t0)
    files: tuple[Path, ...] = ()
    if out_dir is not None:
        files = write_results(table, summary, out_dir)
    return SweepResult(spec, table, summary, files)


# --- the table and the summary ------------------------------------------------------------


#: metrics.json pairs that are null for some runs (stopped before the window): two null columns.
_NULLABLE_PAIRS = ("steady_window_s",)


def flatten(m: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mappings and lists as dotted keys: ``{"a": {"b": [1, 2]}}`` -> a.b.0, a.b.1."""
    out: dict[str, Any] = {}
    for k, v in m.items():
        key = f"{prefix}{k}"
        if v is None and k in _NULLABLE_PAIRS:
            v = [None, None]
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        elif isinstance(v, list | tuple):
            out.update(flatten({str(i): x for i, x in enumerate(v)}, key + "."))
        else:
            out[key] = v
    return out


def results_table(
    runs: Sequence[RunSpec], scenarios: Sequence[Scenario], batch: Sequence[Any]
) -> Any:
    """One row per run: ids, swept key values, the seed it flew, metrics, wall_s."""
    import pandas as pd

    rows = []
    for run, scenario, res in zip(runs, scenarios, batch, strict=True):
        row: dict[str, Any] = {"run": run.run, "grid_point": run.grid_point, "draw": run.draw}
        row.update(dict(run.values))
        row.setdefault(SEED_KEY, scenario.simulation.seed)
        row.update(flatten(res.metrics))
        row["diverged"] = res.diverged
        row["wall_s"] = res.wall_s
        rows.append(row)
    return _typed(pd.DataFrame.from_records(rows))


def _typed(df: Any) -> Any:
    """Numeric columns as float64 even when null in every run (a stable schema); text stays."""
    for col in df.columns:
        if df[col].dtype != object or col == "diverged":
            continue
        values = df[col].dropna()
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
            df[col] = df[col].astype("float64")
    return df


def _params(spec: SweepSpec) -> list[str]:
    return [a.key for a in spec.grid] + [v.key for v in spec.vary]


def _records(df: Any, cols: list[str]) -> list[dict[str, Any]]:
    return [{c: _plain(v) for c, v in rec.items()} for rec in df[cols].to_dict("records")]


def _plain(v: Any) -> Any:
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def summarize(spec: SweepSpec, table: Any, wall_s: float) -> dict[str, Any]:
    """Counts, the best runs by the metric and the robust grid point (best worst case)."""
    metric = spec.metric
    ok = table[table["diverged"].isna() & table[metric].notna()]
    best = ok.sort_values([metric, "run"], kind="stable").head(N_BEST)
    cols = list(dict.fromkeys(["run", *_params(spec), SEED_KEY, metric]))
    return {
        "schema": "quadtune.sweep/1",
        "config": str(spec.config),
        "metric": metric,
        "runs": len(table),
        "grid_points": int(table["grid_point"].nunique()),
        "draws": spec.draws,
        "seed": spec.seed,
        "diverged": int(table["diverged"].notna().sum()),
        "best": _records(best, cols),
        "robust": robust_choice(spec, table),
        "wall_s": round(wall_s, 3),
    }


def worst_case(spec: SweepSpec, table: Any) -> Any:
    """Per grid point: worst (max) and median of the metric over the draws, diverged draws.

    A diverged draw counts as +inf, so a grid point with one is worse than any that never
    diverged.
    """
    value = table[spec.metric].where(table["diverged"].isna(), math.inf).fillna(math.inf)
    by = table.assign(_v=value, _div=table["diverged"].notna()).groupby("grid_point")
    out = by.agg(worst=("_v", "max"), median=("_v", "median"), diverged_draws=("_div", "sum"))
    for a in spec.grid:
        out[a.key] = by[a.key].first()
    return out.reset_index()


def robust_choice(spec: SweepSpec, table: Any) -> dict[str, Any] | None:
    """The grid point with the best worst case over its draws (ties: the better median)."""
    if spec.draws < 2 and not spec.vary:
        return None
    wc = worst_case(spec, table).sort_values(["worst", "median", "grid_point"], kind="stable")
    top = wc.iloc[0]
    return {
        "grid_point": int(top["grid_point"]),
        **{a.key: float(top[a.key]) for a in spec.grid},
        f"worst_{spec.metric}": _plain(float(top["worst"])),
        f"median_{spec.metric}": _plain(float(top["median"])),
        "diverged_draws": int(top["diverged_draws"]),
    }


# --- files --------------------------------------------------------------------------------


def write_results(table: Any, summary: Mapping[str, Any], out_dir: Path) -> tuple[Path, ...]:
    """results.parquet, results.csv and summary.json in ``out_dir``, each written atomically."""
    import io
    import json

    from quadtune.fileio import atomic_write_bytes, atomic_write_text

    paths = (out_dir / "results.parquet", out_dir / "results.csv", out_dir / "summary.json")
    buf = io.BytesIO()
    table.to_parquet(buf, index=False)
    atomic_write_bytes(paths[0], buf.getvalue())
    atomic_write_text(paths[1], table.to_csv(index=False))
    atomic_write_text(paths[2], json.dumps(summary, indent=2, allow_nan=False) + "\n")
    return paths


# --- one row again, the normal way --------------------------------------------------------


def rerun(spec: SweepSpec, row: int, out: Path | None = None) -> Any:
    """Fly run ``row`` through the ``simulate`` path: its ULog and metrics.json in
    ``OUT/run_ROW`` (``out``: the sweep's ``--out``; by default logs/<config name>/sweep/)."""
    from quadtune.sim_output import default_out_dir, simulate_scenario

    out_dir = (out if out is not None else default_out_dir(spec.config) / "sweep") / f"run_{row}"
    runs = plan_runs(spec)
    if not 0 <= row < len(runs):
        raise ConfigError(f"--rerun {row}: expected a run index 0..{len(runs) - 1}")
    make_out_dir(out_dir, "--out", ConfigError)
    scenario = build_run(base_mapping(spec), runs[row], str(spec.config))
    name = f"{spec.config.stem}_run{row}"
    return simulate_scenario(scenario, out_dir, name, source=f"{spec.config} run {row}")
