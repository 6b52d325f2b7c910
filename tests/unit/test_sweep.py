"""`quadtune sweep`: option parsing, run planning and seeds, the table, summary and files."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from quadtune.cli import app
from quadtune.commands import sweep as sw
from quadtune.core.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "configs" / "bench_circle.yaml"
SHORT = ("simulation.duration_s=2",)  # 2 s flights: 0.1-0.2 s each, the transient is in them
runner = CliRunner()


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


def test_vector_element_keys_go_through_the_validator() -> None:
    spec = _spec(vary=(sw.parse_vary("disturbances.com_offset_frd_m[1]=uniform(-0.01,0.01)"),))
    runs, scenarios = sw.build_runs(spec)
    y = dict(runs[0].values)["disturbances.com_offset_frd_m[1]"]
    assert scenarios[0].disturbances.com_offset_frd_m == (0.0, y, 0.0)


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--grid", "gains.kf=1:2:2"], "gains.kf: unknown key; did you mean 'k_f'?"),
        (["--grid", "vehicle.mass_kg=0:1:2"], "vehicle.mass_kg: expected > 0, got 0"),
        (["--vary", "gains.k_f=normal(2,0.1)", "--grid", "gains.k_f=1:2:2"], "swept twice"),
        (["--metric", "wall_s"], "--metric wall_s: expected one of rms_xy_m"),
        (["--grid", "gains.k_f[0]=1:2:2"], "not an element of a fixed-length list"),
    ],
)
def test_bad_sweeps_give_one_error_line_before_any_run(
    args: list[str], expected: str, tmp_path: Path
) -> None:
    res = runner.invoke(app, ["sweep", str(BENCH), "--out", str(tmp_path / "o"), *args])
    assert res.exit_code == 2, res.output
    assert res.stderr.count("\n") == 1 and res.stderr.startswith("error: ")
    assert expected in res.stderr
    assert not (tmp_path / "o" / "results.csv").exists()


def test_out_that_is_a_file_is_refused_before_the_work(tmp_path: Path) -> None:
    target = tmp_path / "taken"
    target.write_text("x")
    res = runner.invoke(app, ["sweep", str(BENCH), "--out", str(target)])
    assert res.exit_code == 2
    assert res.stderr == f"error: --out {target}: exists and is not a directory\n"


@pytest.fixture(scope="module")
def swept(tmp_path_factory) -> tuple[Path, dict]:
    """A 2 x 2 grid (one point diverges at once) x 2 draws through the CLI, in process."""
    out = tmp_path_factory.mktemp("sweep")
    args = ["sweep", str(BENCH), "--set", SHORT[0], "--out", str(out), "--workers", "1"]
    args += ["--grid", "gains.k_f=1.5:3:2", "--grid", "simulation.bound_m=0.5:50:2"]
    args += ["--vary", "disturbances.mass_error_frac=uniform(-0.2,0.2)", "-n", "2", "--json"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    return out, json.loads(res.stdout)


def test_table_has_one_row_per_run_with_params_metrics_and_wall_time(swept) -> None:
    out, summary = swept
    t = pd.read_parquet(out / "results.parquet")
    assert len(t) == summary["runs"] == 8
    for col in ("gains.k_f", "simulation.bound_m", "disturbances.mass_error_frac", sw.SEED_KEY):
        assert col in t.columns
    for col in (*sw.RANKABLE, "saturation.tilt.steps", "saturation.motors.steps", "wall_s"):
        assert pd.api.types.is_numeric_dtype(t[col]), col
    assert (t["wall_s"] > 0).all()
    csv = pd.read_csv(out / "results.csv")
    pd.testing.assert_series_equal(csv["rms_xy_m"], t["rms_xy_m"], check_exact=True)


def test_a_diverged_run_is_a_row_and_the_sweep_goes_on(swept) -> None:
    out, summary = swept
    t = pd.read_parquet(out / "results.parquet")
    boxed = t["simulation.bound_m"] == 0.5  # the start is 0.65 m north of the origin
    assert t.loc[boxed, "diverged"].str.contains("left the bounding box").all()
    assert t.loc[~boxed, "diverged"].isna().all()
    assert summary["diverged"] == int(boxed.sum()) == 4


def test_summary_best_and_robust_choice_recomputed_from_the_table(swept) -> None:
    out, summary = swept
    t = pd.read_parquet(out / "results.parquet")
    ok = t[t["diverged"].isna()].sort_values("rms_xy_m")
    assert [b["run"] for b in summary["best"]] == ok["run"].head(5).tolist()
    worst = ok.groupby("grid_point")["rms_xy_m"].max()
    g = int(worst.idxmin())
    robust = summary["robust"]
    assert robust["grid_point"] == g
    assert robust["worst_rms_xy_m"] == worst[g]
    assert robust["gains.k_f"] == t.loc[t["grid_point"] == g, "gains.k_f"].iloc[0]
    assert json.loads((out / "summary.json").read_text())["robust"] == robust
    assert {p.name for p in out.glob("*.png")} == {"heatmap.png", "monte_carlo.png"}


def test_rerun_flies_the_row_through_simulate_with_the_same_metrics(swept, tmp_path) -> None:
    out, _ = swept
    t = pd.read_parquet(out / "results.parquet")
    row = int(t.loc[t["diverged"].isna(), "run"].iloc[-1])
    args = ["sweep", str(BENCH), "--set", SHORT[0], "--out", str(tmp_path), "--json"]
    args += ["--grid", "gains.k_f=1.5:3:2", "--grid", "simulation.bound_m=0.5:50:2"]
    args += ["--vary", "disturbances.mass_error_frac=uniform(-0.2,0.2)", "-n", "2"]
    res = runner.invoke(app, [*args, "--rerun", str(row)])
    assert res.exit_code == 0, res.output
    run_dir = tmp_path / f"run_{row}"
    assert (run_dir / f"bench_circle_run{row}.ulg").stat().st_size > 0
    assert (run_dir / "path_xy.png").exists()
    metrics = sw.flatten(json.loads((run_dir / "metrics.json").read_text()))
    for key, value in metrics.items():
        if key != "sim_wall_s":
            cell = t.loc[t["run"] == row, key].iloc[0]
            both_missing = value is None and (cell is None or cell != cell)
            assert both_missing or cell == value, key
    assert runner.invoke(app, [*args, "--rerun", "99"]).exit_code == 2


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
