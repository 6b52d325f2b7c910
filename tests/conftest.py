"""Shared pytest fixtures; the helpers they use live in tests/helpers/.

The PX4 sample logs the tests read are in the repository (``tests/data/ulog-samples/``, with
their provenance), so a clone anywhere runs every test but the real-PX4 ones. With
``QUADTUNE_REQUIRE_SHARED=1`` (set by CI) a real-PX4 test skipped because no PX4 build was found
(``../shared/px4-sitl`` or ``QUADTUNE_PX4_SITL``) fails instead.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers.flights import write_synthetic_flight, write_trim_hover_log
from helpers.peers import ParamServerPeer

#: The PX4 sample logs, copied into the repository (README.md there: provenance, licences, sha256).
ULOG_SAMPLES = Path(__file__).resolve().parent / "data" / "ulog-samples"
#: Skip reasons that name this marker are about ../shared (see pytest_runtest_makereport).
NEEDS_SHARED = "needs ../shared"


@pytest.fixture(scope="session")
def ulog_samples() -> Path:
    """Directory of the PX4 sample logs in the repository (a missing one is a broken checkout)."""
    if not (ULOG_SAMPLES / "README.md").is_file():
        pytest.fail(f"the sample logs are missing from {ULOG_SAMPLES}: restore tests/data from git")
    return ULOG_SAMPLES


@pytest.fixture
def px4_sitl(tmp_path):
    """Factory: ``px4_sitl(*params, stock=False)`` boots a real PX4 SITL (SIH) on ports of its
    own, stopped by its PID at teardown. Skips (fails under QUADTUNE_REQUIRE_SHARED=1) without
    a PX4 build."""
    from helpers.px4_sitl import HOW_TO_GET, NEEDS_PX4, Px4Sitl, px4_dir, start_px4

    if px4_dir() is None:
        pytest.skip(f"{NEEDS_SHARED} or QUADTUNE_PX4_SITL ({NEEDS_PX4}): {HOW_TO_GET}")
    started: list[Px4Sitl] = []

    def start(*params: str, stock: bool = False) -> Px4Sitl:
        px4 = start_px4(tmp_path / f"px4-{len(started)}", *params, stock=stock)
        started.append(px4)
        return px4

    yield start
    for px4 in started:
        px4.stop()


@pytest.fixture
def param_server(tmp_path):
    """Factory: ``param_server(*args)`` starts a MAVSDK ParamServer peer, stopped at teardown."""
    peers: list[ParamServerPeer] = []

    def start(*args: str) -> ParamServerPeer:
        peer = ParamServerPeer(args, tmp_path / f"param_server_{len(peers)}.log")
        peers.append(peer)
        return peer

    yield start
    for peer in peers:
        peer.stop()


@pytest.fixture
def udp_relay():
    """Factory: ``udp_relay(server_port, **faults)`` starts a relay thread (helpers/udp_relay)."""
    from helpers.udp_relay import UdpRelay

    relays: list[UdpRelay] = []

    def start(server_port: int, **kw) -> UdpRelay:
        relay = UdpRelay(server_port, **kw).start()
        relays.append(relay)
        return relay

    yield start
    for relay in relays:
        relay.close()


@pytest.fixture
def synthetic_flight(tmp_path):
    """Factory: ``synthetic_flight(name="f.ulg", **options)`` writes a flight, returns its path."""

    def make(name: str = "flight.ulg", **options) -> Path:
        return write_synthetic_flight(tmp_path / name, **options)

    return make


# --- trim: a synthetic hover log and the closed verification loop (tests/*/test_trim_*.py) --------


@pytest.fixture
def trim_hover_log(tmp_path):
    """Factory: ``trim_hover_log(name, omit=(...))`` writes a synthetic hover, returns its path."""

    def make(name: str = "hover.ulg", omit: tuple[str, ...] = ()) -> Path:
        return write_trim_hover_log(tmp_path / name, omit)

    return make


@pytest.fixture(scope="session")
def trim_loop(tmp_path_factory):
    """The closed trim loop run once through the CLI: simulate the CoM-offset hover, trim
    it (``--write`` into a copy of the config), simulate the copy, trim again with ``--compare``.

    Returns ``d`` (metrics.json's ``disturbance_torque_nm``), the two trim JSON documents
    ``first``/``second``, the paths ``trimmed`` (config), ``before_log`` and ``png``.
    """
    import json
    import shutil

    import numpy as np
    from typer.testing import CliRunner

    from quadtune.cli import app

    config = Path(__file__).resolve().parents[1] / "configs" / "hover_com_offset.yaml"
    if not config.is_file():
        pytest.skip(f"{config} not available")
    runner = CliRunner()

    def run(*args):
        res = runner.invoke(app, [str(a) for a in args])
        assert res.exit_code == 0, res.output
        return json.loads(res.stdout)

    tmp = tmp_path_factory.mktemp("trim_loop")
    metrics = run("simulate", config, "--out", tmp / "before", "--no-plots", "--json")
    before_log = tmp / "before" / f"{config.stem}.ulg"
    trimmed = tmp / "hover_trimmed.yaml"
    shutil.copy(config, trimmed)
    first = run("trim", before_log, "--config", config, "--write", trimmed, "--json")
    run("simulate", trimmed, "--out", tmp / "after", "--no-plots", "--json")
    after_log = tmp / "after" / f"{trimmed.stem}.ulg"
    png = tmp / "before_after.png"
    second = run(
        "trim", after_log, "--config", trimmed, "--compare", before_log, "--plot", png, "--json"
    )
    return {
        "d": np.array(metrics["disturbance_torque_nm"]),
        "config": config,
        "first": first,
        "second": second,
        "trimmed": trimmed,
        "before_log": before_log,
        "png": png,
    }


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Under ``QUADTUNE_REQUIRE_SHARED=1`` a skip for want of ../shared is a failure."""
    import os

    outcome = yield
    report = outcome.get_result()
    if os.environ.get("QUADTUNE_REQUIRE_SHARED") != "1" or not report.skipped:
        return
    reason = str(report.longrepr[2]) if isinstance(report.longrepr, tuple) else ""
    if NEEDS_SHARED in reason:
        report.outcome = "failed"
        report.longrepr = f"QUADTUNE_REQUIRE_SHARED=1 but skipped: {reason}"


# --- tiers: ``pytest -m "not slow"`` is the fast inner loop (docs/testing.md) -------

#: Modules whose every test is slow: real peers over UDP, subprocess fleets, Dask clusters,
#: whole simulated flights or compiled-engine sweeps, headless Chromium, the wheel build.
SLOW_MODULES = frozenset(
    {
        "test_analyze_many.py",  # a local review server and many logs
        "test_analyze_many_dask.py",  # a private Dask cluster
        "test_analyze_report.py",  # headless Chromium
        "test_analyze_sitl.py",  # a sitl stand-in flown for laps
        "test_design.py",  # verification flights
        "test_engine.py",  # the compiled loop against the Python loop, every scenario
        "test_gain_swap.py",  # swapped gains flown in both loops
        "test_fly_fake.py",  # whole flights against the in-memory PX4
        "test_fly_sitl.py",  # twelve flights through two sitl stand-ins
        "test_fuzz.py",  # hundreds of mutated logs and configs in a limited child
        "test_mavlink_peer.py",  # the MAVSDK ParamServer, one process per test
        "test_param_server_udp.py",  # the parameter server over UDP
        "test_plots_simulate.py",  # every simulate PNG drawn
        "test_px4_model.py",  # the PX4 model flown for tens of seconds
        "test_refderiv.py",  # the law's derivatives along whole rigid-body flights
        "test_roundtrip.py",  # simulate then analyze, per scenario
        "test_sitl_udp.py",  # the sitl stand-in over UDP
        "test_sweep_cli.py",  # sweeps of simulated flights
        "test_sweep_dask.py",  # a private Dask cluster
        "test_trim_loop.py",  # the closed trim loop: two simulations and two trims
        "test_upload_real_safety.py",  # the real prompt and real link against the peer
        "test_wheel.py",  # builds and installs the wheel
    }
)


#: Single tests of otherwise fast modules that take seconds (subprocesses as another user,
#: plots and HTML written end to end, whole simulated flights).
SLOW_TESTS = frozenset(
    {
        "test_bad_input.py::test_permissions_without_roots_override",
        "test_trim_write_files.py::test_read_only_directory_is_one_error_line_without_roots_override",
        "test_analyze.py::test_cli_plots_and_html",
        "test_analyze.py::test_property_analyze_damaged_files_never_crash",  # hypothesis
        "test_ulog_writer.py::test_property_round_trip",  # hypothesis
        "test_ulog_reader.py::test_property_truncated_iff_cut_inside_a_message",  # hypothesis
        "test_ulog_reader.py::test_property_damaged_files_never_crash",  # hypothesis
    }
)


def pytest_collection_modifyitems(config, items) -> None:
    """Mark the slow tier: the modules and tests above, and every real-PX4 test."""
    for item in items:
        name = f"{item.path.name}::{item.originalname}"
        if (
            item.path.name in SLOW_MODULES
            or name in SLOW_TESTS
            or item.get_closest_marker("px4") is not None
        ):
            item.add_marker(pytest.mark.slow)
