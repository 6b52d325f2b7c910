"""`quadtune sweep` in process: option parsing, run planning and seeds, worst cases, mass error."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from quadtune.commands import sweep as sw
from quadtune.core.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "configs" / "bench_circle.yaml"
SHORT = ("simulation.duration_s=2",)  # 2 s flights: 0.1-0.2 s each, the transient is in them


def test_linear_and_log_grids() -> None:
    assert sw.parse_grid("gains.k_f=1:3:3") == sw.GridAxis("gains.k_f", (1.0, 2.0, 3.0))
    axis = sw.parse_grid("gains.k_z=log:0.1:10:3")
    assert axis.values == pytest.approx((0.1, 1.0, 10.0), rel=1e-12)


@pytest.mark.parametrize(
    "text", ["gains.k_f", "gains.k_f=1:3", "gains.k_f=a:3:2", "gains.k_f=1:3:0", "x=log:0:1:3"]
)
def test_bad_grid_is_a_config_error(text: str) -> None:
    with pytest.raises(ConfigError):
        sw.parse_grid(text)


def test_vary_distributions() -> None:
    assert sw.parse_vary("vehicle.mass_kg=normal(1, 0.1)") == sw.Vary(
        "vehicle.mass_kg", "normal", (1.0, 0.1)
    )
    v = sw.parse_vary("controller.ref_derivatives=choice(zero,filtered)")
    assert v.args == ("zero", "filtered")
    for bad in ("k=normal(1)", "k=poisson(1)", "k=uniform(a,b)", "k=normal(0,-1)", "k=choice"):
        with pytest.raises(ConfigError):
            sw.parse_vary(bad)


def _spec(**kw) -> sw.SweepSpec:  # type: ignore[no-untyped-def]
    return sw.SweepSpec(BENCH, SHORT, **kw)


def test_runs_are_reproducible_and_draws_shared_by_grid_points() -> None:
    spec = _spec(
        grid=(sw.parse_grid("gains.k_f=1:3:2"),),
        vary=(sw.parse_vary("vehicle.mass_kg=uniform(0.8,1.2)"),),
        draws=3,
        seed=7,
    )
    runs = sw.plan_runs(spec)
    assert runs == sw.plan_runs(spec)
    assert [r.run for r in runs] == list(range(6))
    assert [(r.grid_point, r.draw) for r in runs][:4] == [(0, 0), (0, 1), (0, 2), (1, 0)]
    first, second = dict(runs[1].values), dict(runs[4].values)
    assert first["gains.k_f"] == 1.0 and second["gains.k_f"] == 3.0
    assert first["vehicle.mass_kg"] == second["vehicle.mass_kg"]  # the same draw
    assert first[sw.SEED_KEY] == second[sw.SEED_KEY]
    seeds = {dict(r.values)[sw.SEED_KEY] for r in runs}
    assert len(seeds) == 3
    other = sw.plan_runs(sw.SweepSpec(BENCH, SHORT, spec.grid, spec.vary, 3, seed=8))
    assert dict(other[1].values)[sw.SEED_KEY] not in seeds


def test_grid_only_sweep_keeps_the_config_seed() -> None:
    runs = sw.plan_runs(_spec(grid=(sw.parse_grid("gains.k_f=1:3:2"),)))
    assert all(sw.SEED_KEY not in dict(r.values) for r in runs)


def test_whole_number_grid_values_of_an_integer_key_are_integers() -> None:
    runs, scenarios = sw.build_runs(_spec(grid=(sw.parse_grid("simulation.seed=0:20:3"),)))
    assert [dict(r.values)[sw.SEED_KEY] for r in runs] == [0, 10, 20]
    assert [s.simulation.seed for s in scenarios] == [0, 10, 20]


def test_vector_element_keys_go_through_the_validator() -> None:
    spec = _spec(vary=(sw.parse_vary("disturbances.com_offset_frd_m[1]=uniform(-0.01,0.01)"),))
    runs, scenarios = sw.build_runs(spec)
    y = dict(runs[0].values)["disturbances.com_offset_frd_m[1]"]
    assert scenarios[0].disturbances.com_offset_frd_m == (0.0, y, 0.0)


def test_worst_case_counts_a_diverged_draw_as_worst() -> None:
    spec = _spec(grid=(sw.parse_grid("gains.k_f=1:2:2"),), draws=2)
    table = pd.DataFrame(
        {
            "run": [0, 1, 2, 3],
            "grid_point": [0, 0, 1, 1],
            "draw": [0, 1, 0, 1],
            "gains.k_f": [1.0, 1.0, 2.0, 2.0],
            "rms_xy_m": [0.01, 0.02, 0.001, np.nan],
            "diverged": [None, None, None, "at t=1.000 s: the state became NaN"],
        }
    )
    wc = sw.worst_case(spec, table)
    assert wc["worst"].tolist() == [0.02, math.inf]
    assert sw.robust_choice(spec, table)["grid_point"] == 0


@pytest.mark.parametrize("model", ["rigid_body", "thesis"])
def test_mass_error_gives_the_altitude_offset_the_law_predicts(model: str) -> None:
    """The controller thrusts for vehicle.mass_kg; a plant (1 + e) times heavier settles where
    the commanded acceleration holds the extra weight: a_cmd = e g = -k_z alpha_z Z, so
    Z = -e g / (k_z alpha_z) (1.15 m here; zero if the controller knew the true mass). Measured
    within 3e-4 of it from 6 s on (the transient's tail, motor lag); 0.5 % is the margin."""
    from quadtune.config import load_config
    from quadtune.core.params import G_M_S2
    from quadtune.sim.metrics import fly

    e = 0.2
    over = ["simulation.duration_s=8", "simulation.steady_start_s=6", f"simulation.model={model}"]
    s = load_config(BENCH, [*over, f"disturbances.mass_error_frac={e}"])
    _, m = fly(s)
    assert m["rms_z_m"] == pytest.approx(e * G_M_S2 / (s.gains.k_z * s.gains.alpha_z), rel=5e-3)
