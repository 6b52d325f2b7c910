"""`quadtune sweep` end to end through the CLI: errors before work, the files, the summary,
a diverged row, and --rerun through simulate."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from quadtune.cli import app
from quadtune.commands import sweep as sw

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "configs" / "bench_circle.yaml"
SHORT = ("simulation.duration_s=2",)  # 2 s flights: the transient is in them
runner = CliRunner()


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--grid", "gains.kf=1:2:2"], "gains.kf: unknown key; did you mean 'k_f'?"),
        (["--grid", "vehicle.mass_kg=0:1:2"], "vehicle.mass_kg: expected > 0, got 0"),
        (["--vary", "gains.k_f=normal(2,0.1)", "--grid", "gains.k_f=1:2:2"], "swept twice"),
        (["--metric", "wall_s"], "--metric wall_s: expected one of rms_xy_m"),
        (["--grid", "gains.k_f[0]=1:2:2"], "not an element of a fixed-length list"),
        (["--grid", "simulation.seed=0:1:3"], "simulation.seed: expected an integer, got 0.5"),
        (["--scheduler", "localhost"], "--scheduler localhost: expected tcp://HOST:PORT"),
    ],
)
def test_bad_sweeps_give_one_error_line_before_any_run(
    args: list[str], expected: str, tmp_path: Path
) -> None:
    res = runner.invoke(app, ["sweep", str(BENCH), "--out", str(tmp_path / "o"), *args])
    assert res.exit_code == 2, res.output
    assert res.stderr.count("\n") == 1 and res.stderr.startswith("error: ")
    assert expected in res.stderr
    assert not (tmp_path / "o").exists()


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
