"""``quadtune sitl -i N`` takes PX4 SITL's ports for instance N, so stand-ins run side by side."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest

from quadtune.commands import sitl as cmd
from quadtune.core.errors import ConfigError

INSTANCES = (201, 202)  # far from the 0..39 that people and the PX4 tests use


def test_instance_ports_are_px4s():
    ports = cmd.instance_ports(3)
    assert ports["offboard_local"] == ("127.0.0.1", 14583)
    assert ports["offboard_remote"] == ("127.0.0.1", 14543)
    assert ports["gcs_local"] == ("127.0.0.1", 18573)
    assert ports["gcs_remote"] == ("127.0.0.1", 14553)
    assert ports["truth_remote"] == ("127.0.0.1", 19413)
    moved = cmd.instance_ports(3, offboard_port=40001, gcs_port=40002, truth_port=40003)
    assert moved["offboard_remote"][1] == 40001 and moved["gcs_remote"][1] == 40002
    assert moved["truth_remote"][1] == 40003 and moved["offboard_local"][1] == 14583
    with pytest.raises(ConfigError, match="--gcs-port"):
        cmd.instance_ports(0, gcs_port=70000)


def test_two_stand_ins_run_side_by_side(tmp_path):
    results: dict[int, cmd.SitlResult] = {}

    def run(i: int) -> None:
        opts = cmd.SitlOptions.for_instance(
            i, out_dir=tmp_path / str(i), duration_s=0.5, speed=5.0, estimator="ideal"
        )
        results[i] = cmd.run_sitl(Path("sih_circle"), (), opts)

    threads = [threading.Thread(target=run, args=(i,)) for i in INSTANCES]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60.0)
    assert sorted(results) == list(INSTANCES)
    for i, res in results.items():
        assert res.stop_reason == "duration" and res.ulog_path.is_file()
        assert res.links["offboard"]["local"] == ["127.0.0.1", 14580 + i]
        assert res.links["offboard"]["remote"] == ["127.0.0.1", 14540 + i]
        assert res.links["gcs"]["remote"] == ["127.0.0.1", 14550 + i]
