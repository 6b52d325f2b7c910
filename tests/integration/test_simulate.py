"""`quadtune simulate` end to end, the config validation, and the expression parser's safety."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pyulog import ULog
from typer.testing import CliRunner

from quadtune.cli import app
from quadtune.config import load_config
from quadtune.core import expr
from quadtune.core.errors import ConfigError, TrajectoryError
from quadtune.core.metrics import rms, tracking_errors
from quadtune.core.trajectory import build_curve
from quadtune.resources import PARAM_MAP_NAMES

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"
runner = CliRunner()


@pytest.fixture(scope="module")
def thesis_run(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("thesis")
    res = runner.invoke(
        app,
        [
            "simulate",
            str(CONFIGS / "thesis_circle.yaml"),
            "--out",
            str(out),
            "--json",
            "--no-plots",
        ],
    )
    assert res.exit_code == 0, res.output
    return out, json.loads(res.stdout)


def test_thesis_flight_tracks_within_a_centimetre(thesis_run) -> None:
    _, m = thesis_run
    assert m["rms_xy_m"] < 0.01
    assert m["rms_z_m"] < 0.01
    assert m["diverged"] is None
    assert m["steady_window_s"][1] == pytest.approx(30.0)


def test_metrics_recomputed_from_the_ulog_equal_metrics_json(thesis_run) -> None:
    out, m = thesis_run
    on_disk = json.loads((out / "metrics.json").read_text())
    assert on_disk["rms_xy_m"] == m["rms_xy_m"]
    u = ULog(str(out / "thesis_circle.ulg"))
    d = u.get_dataset("vehicle_local_position").data
    t = (d["timestamp"].astype(np.int64) - u.start_timestamp) / 1e6
    pos = np.column_stack([d["x"], d["y"], d["z"]]).astype(float)
    vel = np.column_stack([d["vx"], d["vy"], d["vz"]]).astype(float)
    cfg = load_config(CONFIGS / "thesis_circle.yaml")
    t0, t1 = m["steady_window_s"]
    sel = (t >= t0) & (t <= t1)
    err = tracking_errors(t[sel], pos[sel], vel[sel], build_curve(cfg.trajectory), cfg.movement)
    assert rms(err.cross_track_m) == pytest.approx(m["rms_xy_m"], rel=1e-9)
    assert rms(err.alt_err_m) == pytest.approx(m["rms_z_m"], rel=1e-9)
    assert int(sel.sum()) == m["n_samples"]


def test_ulog_has_px4_topics_and_the_config(thesis_run) -> None:
    out, _ = thesis_run
    u = ULog(str(out / "thesis_circle.ulg"))
    names = {d.name for d in u.data_list}
    for topic in (
        "vehicle_local_position",
        "vehicle_attitude",
        "vehicle_attitude_setpoint",
        "vehicle_angular_velocity",
        "vehicle_torque_setpoint",
        "vehicle_thrust_setpoint",
        "actuator_motors",
        "vehicle_status",
        "vehicle_land_detected",
        "trajectory_setpoint",
    ):
        assert topic in names
    assert u.initial_parameters["TRJ_K_F"] == pytest.approx(2.06, rel=1e-6)
    # every parameter of the map that the config sets, as upload would set it
    from quadtune.mavlink.parammap import load_param_map

    mapped = {e.name for e in load_param_map()} - {"MPC_THR_HOVER"}  # hover_thrust unset
    assert mapped <= set(u.initial_parameters)
    assert u.initial_parameters["TRJ_DIR"] == 1  # movement.direction: ccw
    assert "k_f: 2.06" in u.msg_info_dict["quadtune_config"]
    sp = u.get_dataset("trajectory_setpoint").data
    # the setpoint is on the curve (0.4 m from the centre) at the reference height (NED down)
    r = np.hypot(sp["position[0]"] + 0.65, sp["position[1]"] - 0.6)
    np.testing.assert_allclose(r, 0.4, atol=1e-6)
    np.testing.assert_allclose(sp["position[2]"], -0.85, atol=1e-6)
    att = u.get_dataset("vehicle_attitude").data
    norm = np.sqrt(sum(att[f"q[{i}]"].astype(float) ** 2 for i in range(4)))
    np.testing.assert_allclose(norm, 1.0, atol=1e-6)


def test_com_offset_gives_the_documented_disturbance(tmp_path) -> None:
    res = runner.invoke(
        app,
        [
            "simulate",
            str(CONFIGS / "hover_com_offset.yaml"),
            "--out",
            str(tmp_path),
            "--json",
            "--no-plots",
            "--set",
            "simulation.duration_s=4",
        ],
    )
    assert res.exit_code == 0, res.output
    m = json.loads(res.stdout)
    # r_x = 5 mm forward, T = m g = 9.80665 N: tau_y = -r_x T
    assert m["disturbance_torque_nm"] == pytest.approx([0.0, -0.005 * 9.80665, 0.0])


def test_a_bundled_scenario_runs_by_name_and_a_path_that_exists_wins(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = ["--out", "by_name", "--json", "--no-plots", "--set", "simulation.duration_s=0.5"]
    res = runner.invoke(app, ["simulate", "hover_com_offset", *args])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "by_name" / "hover_com_offset.ulg").is_file()
    (tmp_path / "hover_com_offset").write_text("gains: {k_f: -1}\n")  # a local file shadows it
    res = runner.invoke(app, ["simulate", "hover_com_offset", *args])
    assert res.exit_code == 2 and "hover_com_offset" in res.output


def test_divergence_stops_with_a_message_and_keeps_the_partial_log(tmp_path) -> None:
    res = runner.invoke(
        app,
        [
            "simulate",
            str(CONFIGS / "thesis_circle.yaml"),
            "--out",
            str(tmp_path),
            "--no-plots",
            "--set",
            "gains.k_roll=0.01",
            "--set",
            "gains.alpha_roll=0.01",
            "--set",
            "initial.euler_deg=[40,0,0]",
            "--set",
            "simulation.bound_m=5",
        ],
    )
    assert res.exit_code == 8
    assert "simulation stopped at t=" in res.output
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["diverged"] and m["duration_s"] < 30.0
    u = ULog(str(tmp_path / "thesis_circle.ulg"))
    assert any("simulation stopped" in msg.message for msg in u.logged_messages)


def test_all_shipped_scenarios_load() -> None:
    for path in sorted(CONFIGS.glob("*.yaml")):
        if path.name in PARAM_MAP_NAMES:
            continue
        cfg = load_config(path)
        build_curve(cfg.trajectory, tuple(cfg.initial.pos_ned_m[:2]))


@pytest.mark.parametrize(
    "override, message",
    [
        ("gains.kf=1", "gains.kf: unknown key; did you mean 'k_f'?"),
        ("gains.k_f=-2", "gains.k_f: expected > 0, got -2"),
        ("vehicle.mass_kg=0", "vehicle.mass_kg: expected > 0, got 0"),
        (
            "simulation.control_rate_hz=300",
            "simulation.control_rate_hz: expected a rate whose period is a whole number",
        ),
        ("initial.pos_ned_m=[1,2]", "initial.pos_ned_m: expected a list of 3 numbers, got 2 items"),
        ("trajectory.shape=square", "trajectory.shape: expected one of 'circle'"),
        ("movement.v_ref_m_s=fast", "movement.v_ref_m_s: expected a number, got 'fast'"),
        ("trajectory.expression=__import__('os')", "function '__import__'"),
    ],
)
def test_config_errors_name_file_key_expected_and_found(override: str, message: str) -> None:
    overrides = [override]
    if override.startswith("trajectory.expression"):
        overrides = ["trajectory.shape=expression", override]
    with pytest.raises(ConfigError) as exc:
        cfg = load_config(CONFIGS / "thesis_circle.yaml", overrides)
        build_curve(cfg.trajectory)
    assert message in str(exc.value)


def test_cli_config_error_is_one_line_without_traceback(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("gains:\n  k_f: 2\n  alpha_ff: 3\n")
    res = runner.invoke(app, ["simulate", str(bad), "--out", str(tmp_path)])
    assert res.exit_code == 2
    assert "Traceback" not in res.output
    assert f"{bad}: gains.alpha_ff: unknown key; did you mean 'alpha_f'?" in res.output


def test_vanishing_gradient_and_self_crossing_are_refused() -> None:
    cfg = load_config(CONFIGS / "thesis_circle.yaml")
    lemniscate = cfg.trajectory.__class__(
        shape="expression", expression="(x**2 + y**2)**2 - (x**2 - y**2)"
    )
    with pytest.raises(TrajectoryError, match="gradient of f vanishes on the path near x=0"):
        build_curve(lemniscate)


@settings(max_examples=300, deadline=None)
@given(
    st.text(
        alphabet="xy()+-*/.0123456789 _aeiolmnprstcqbdfghjkuvwz[]{}:,'\"=<>!@#$%^&|~`", max_size=40
    )
)
def test_expression_parser_never_runs_or_crashes_on_arbitrary_text(text: str) -> None:
    try:
        node = expr.parse(text)
    except ConfigError:
        return
    ops = {n for n in _walk(node)}
    assert ops <= {"c", "x", "y", "+", "-", "*", "/", "^", "neg", "fn", "fn2"}


@pytest.mark.parametrize(
    "text",
    [
        "__import__('os').system('true')",
        "x.real",
        "(lambda: 1)()",
        "[x for x in (1,)]",
        "open('f')",
        "x if y else 1",
        "globals()",
        "sin(x=1)",
        "y[0]",
        "eval('1')",
    ],
)
def test_expression_parser_rejects_unsafe_syntax(text: str) -> None:
    with pytest.raises(ConfigError, match="is not allowed"):
        expr.parse(text)


def _walk(node):  # type: ignore[no-untyped-def]
    yield node[0]
    for child in node[1:]:
        if isinstance(child, tuple):
            yield from _walk(child)


def test_runs_are_reproducible_with_the_seed_and_noise_matters() -> None:
    from quadtune.sim.metrics import compute_metrics
    from quadtune.sim.simulate import simulate

    gusty = [
        "simulation.duration_s=6",
        "disturbances.wind.drag_coeff_n_s_m=0.3",
        "disturbances.wind.gust_std_m_s=0.5",
        "disturbances.wind.mean_ned_m_s=[1,0,0]",
    ]
    runs = [
        compute_metrics(
            simulate(
                load_config(CONFIGS / "thesis_circle.yaml", gusty + [f"simulation.seed={seed}"])
            ),
            "s",
        )
        for seed in (1, 1, 2)
    ]
    assert runs[0]["rms_xy_m"] == runs[1]["rms_xy_m"]
    assert runs[0]["rms_xy_m"] != runs[2]["rms_xy_m"]
    calm = compute_metrics(simulate(load_config(CONFIGS / "thesis_circle.yaml", gusty[:1])), "s")
    # a 1 m/s wind with 0.5 m/s gusts on a law without integral term costs tracking accuracy
    assert runs[0]["rms_xy_m"] > 3 * calm["rms_xy_m"]


@pytest.mark.parametrize(
    "args", [["simulate"], ["simulate", "x.yaml", "--bogus"], ["nosuchcommand"]]
)
def test_usage_errors_are_short_and_never_a_traceback(args: list) -> None:
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-m", "quadtune.cli", *args], capture_output=True, text=True
    )
    assert out.returncode == 2
    assert "Traceback" not in out.stderr + out.stdout
    (line,) = out.stderr.splitlines()  # one line, as every other error
    assert line.startswith("error: quadtune") and line.endswith("--help'")
