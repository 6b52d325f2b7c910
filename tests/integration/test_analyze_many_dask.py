"""analyze over many logs on a real Dask cluster: the table equals the local one, exactly.

One module-scoped ``LocalCluster`` (two worker processes, TCP on 127.0.0.1, ports picked by the
OS) serves every test here. Its workers read the logs by their absolute paths, as workers on
other machines would on a shared filesystem.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from helpers.dask_cluster import local_cluster
from helpers.flights import write_px4_circle_flight
from helpers.samples import V18, V116
from typer.testing import CliRunner

from quadtune.analysis.result import AnalyzeOptions
from quadtune.cli import app
from quadtune.commands.analyze import analyze_many

REPO = Path(__file__).resolve().parents[2]
CIRCLE = REPO / "configs" / "thesis_circle.yaml"
runner = CliRunner()


@pytest.fixture(scope="module")
def cluster():  # type: ignore[no-untyped-def]
    with local_cluster() as c:
        yield c


@pytest.fixture(scope="module")
def fleet(tmp_path_factory, ulog_samples) -> list[Path]:
    """Two simulated circle flights, a file that is not a ULog, and two real PX4 logs."""
    d = tmp_path_factory.mktemp("fleet")
    write_px4_circle_flight(d / "a.ulg")
    write_px4_circle_flight(d / "b.ulg", reverse=True, seed=1)
    (d / "broken.ulg").write_text("this is not a ULog\n")
    return [d / "a.ulg", ulog_samples / V116, d / "broken.ulg", d / "b.ulg", ulog_samples / V18]


@pytest.fixture(scope="module")
def local_table(fleet) -> pd.DataFrame:
    """The reference: every log in this process, one after the other."""
    return analyze_many(fleet, AnalyzeOptions(config=CIRCLE), jobs=1).table


def test_cluster_table_equals_the_local_one_exactly(cluster, fleet, local_table) -> None:  # type: ignore[no-untyped-def]
    res = analyze_many(fleet, AnalyzeOptions(config=CIRCLE), scheduler=cluster.scheduler_address)
    assert res.n_logs == 5 and res.n_failed == 1
    # no wall-time column in this table: every column must match, bit for bit
    pd.testing.assert_frame_equal(res.table, local_table, check_exact=True)
    heads = local_table[~local_table["is_segment"]]
    assert list(heads["file"]) == [str(p) for p in fleet]  # in the order given
    bad = heads[heads["file"] == str(fleet[2])].iloc[0]
    assert bad["error"].startswith(str(fleet[2])) and "ULog" in bad["error"]
    assert heads["error"].isna().sum() == 4 and heads["rms_xy_m"].notna().sum() == 4


def test_cli_on_the_cluster_writes_the_same_parquet(cluster, fleet, local_table, tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "fleet.parquet"
    args = ["analyze", *map(str, fleet), "-c", str(CIRCLE), "--parquet", str(out), "--json"]
    res = runner.invoke(app, [*args, "--scheduler", cluster.scheduler_address])
    assert res.exit_code == 12, res.output  # the broken log is a row with its error
    assert json.loads(res.stdout)["n_failed"] == 1
    assert res.stderr.count("error: ") == 1 and "broken.ulg" in res.stderr
    pd.testing.assert_frame_equal(pd.read_parquet(out), local_table, check_exact=True)


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (["--scheduler", "127.0.0.1:8786"], "--scheduler 127.0.0.1:8786: expected tcp://HOST:PORT"),
        (["--scheduler", "tcp://127.0.0.1:1", "-j", "2"], "--jobs 2: local worker processes"),
        (["-c", "no_such_config.yaml"], "no_such_config.yaml: config file not found"),
    ],
)
def test_bad_options_are_one_error_before_any_log_is_read(fleet, extra, words) -> None:
    res = runner.invoke(app, ["analyze", str(fleet[0]), str(fleet[3]), *extra])
    assert res.exit_code == 2, res.output
    assert res.stderr.count("\n") == 1 and words in res.stderr and res.stdout == ""


def test_the_config_is_named_so_that_any_worker_can_read_it(monkeypatch) -> None:
    from quadtune.commands.analyze import _for_workers

    monkeypatch.chdir(REPO)
    relative = _for_workers(AnalyzeOptions(config=Path("configs/thesis_circle.yaml")))
    assert relative.config == CIRCLE  # absolute: a worker's directory is not this one
    bundled = _for_workers(AnalyzeOptions(config=Path("thesis_circle")))
    assert bundled.config == Path("thesis_circle")  # each worker finds its installed copy
