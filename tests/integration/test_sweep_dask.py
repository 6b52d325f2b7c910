"""The sweep on a real Dask cluster: the table is the same, bitwise, whatever the scheduler.

One module-scoped ``LocalCluster`` (two worker processes, TCP on 127.0.0.1, ports picked by the
OS) serves every test here; starting it costs a few seconds.
"""

from __future__ import annotations

import logging
import socket
from pathlib import Path

import pandas as pd
import pytest
from helpers.dask_cluster import local_cluster
from typer.testing import CliRunner

from quadtune.cli import app
from quadtune.commands import sweep as sw
from quadtune.core.errors import ClusterError
from quadtune.parallel import dask_client, map_chunks

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "configs" / "bench_circle.yaml"
# wall times are measurements, not results: every other column must match exactly
WALL = ["wall_s", "sim_wall_s"]
runner = CliRunner()


@pytest.fixture(scope="module")
def cluster():  # type: ignore[no-untyped-def]
    with local_cluster() as c:
        yield c


def _spec() -> sw.SweepSpec:
    """6 grid points x 2 draws of 2 s flights, with gusts and sensor noise (seeded)."""
    return sw.SweepSpec(
        BENCH,
        (
            "simulation.duration_s=2",
            "disturbances.wind.gust_std_m_s=0.5",
            "disturbances.wind.drag_coeff_n_s_m=0.2",
            "sensors.position.pos_noise_std_m=0.002",
        ),
        grid=(sw.parse_grid("gains.k_f=1.5:3:3"), sw.parse_grid("gains.k_z=log:1:2:2")),
        vary=(sw.parse_vary("disturbances.mass_error_frac=normal(0,0.1)"),),
        draws=2,
        seed=3,
    )


@pytest.fixture(scope="module")
def local_table() -> pd.DataFrame:
    """The reference: one in-process worker, one run per task."""
    return sw.sweep(_spec(), workers=1, chunk_size=1).table


@pytest.mark.parametrize("chunk", [None, 5])
def test_cluster_table_equals_local_bitwise(cluster, local_table, chunk) -> None:  # type: ignore[no-untyped-def]
    table = sw.sweep(_spec(), scheduler=cluster.scheduler_address, chunk_size=chunk).table
    assert table["diverged"].isna().all()
    assert table["rms_xy_m"].nunique() == len(table)  # every run differs: noise and draws act
    pd.testing.assert_frame_equal(
        table.drop(columns=WALL), local_table.drop(columns=WALL), check_exact=True
    )


def test_cli_on_the_cluster_writes_the_same_parquet(cluster, local_table, tmp_path) -> None:  # type: ignore[no-untyped-def]
    spec = _spec()
    args = ["sweep", str(BENCH), "--out", str(tmp_path), "--json", "--no-plots", "--seed", "3"]
    for item in spec.overrides:
        args += ["--set", item]
    args += ["--grid", "gains.k_f=1.5:3:3", "--grid", "gains.k_z=log:1:2:2", "-n", "2"]
    args += ["--vary", "disturbances.mass_error_frac=normal(0,0.1)"]
    res = runner.invoke(app, [*args, "--scheduler", cluster.scheduler_address])
    assert res.exit_code == 0, res.output
    table = pd.read_parquet(tmp_path / "results.parquet")
    pd.testing.assert_frame_equal(
        table.drop(columns=WALL), local_table.drop(columns=WALL), check_exact=True
    )


def _double(items: list[int]) -> list[int]:
    return [2 * i for i in items]


def test_map_chunks_keeps_item_order_over_any_chunking(cluster) -> None:  # type: ignore[no-untyped-def]
    items = list(range(23))
    seen: list[tuple[int, int]] = []
    for size in (1, 4, 23, 100):
        out = map_chunks(
            _double,
            items,
            scheduler=cluster.scheduler_address,
            chunk_size=size,
            progress=lambda d, t: seen.append((d, t)),
        )
        assert out == [2 * i for i in items]
    assert seen[-1] == (23, 23)


def test_unreachable_scheduler_is_one_cluster_error() -> None:
    with socket.socket() as s:  # a port nobody listens on once it is closed
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ClusterError, match=f"--scheduler tcp://127.0.0.1:{port}: cannot connect"):  # noqa: SIM117
        with dask_client(f"tcp://127.0.0.1:{port}", connect_timeout_s=1.0):
            pass


def test_a_scheduler_without_workers_is_one_cluster_error(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import distributed

    monkeypatch.setattr("quadtune.parallel.WORKER_WAIT_S", 1.0)
    with (
        distributed.LocalCluster(
            n_workers=0,
            processes=False,
            dashboard_address="127.0.0.1:0",
            silence_logs=logging.ERROR,
        ) as empty,
        distributed.Client(empty, set_as_default=False) as client,
        pytest.raises(ClusterError, match="no workers connected in 1 s"),
    ):
        map_chunks(_double, [1, 2], client=client, progress=None, chunk_size=None)
