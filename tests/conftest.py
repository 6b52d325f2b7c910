"""Shared pytest fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

#: The shared PX4 sample logs, beside the repository (never copied into it).
ULOG_SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "ulog-samples"


@pytest.fixture(scope="session")
def ulog_samples() -> Path:
    """Directory of the shared PX4 sample logs; skips when it is not available."""
    if not ULOG_SAMPLES.is_dir():
        pytest.skip(f"shared ULog samples not found at {ULOG_SAMPLES}")
    return ULOG_SAMPLES


# --- MAVLink parameter-server peers (tests/test_mavlink_*.py) ------------------------------------

_TESTS = Path(__file__).resolve().parent


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ParamServerPeer:
    """A running ``tests/mavsdk_param_server.py`` subprocess; ``url`` is the client's URL."""

    def __init__(self, args: tuple[str, ...], log_path: Path) -> None:
        import subprocess
        import sys

        self.port = free_udp_port()
        self.url = f"udpout:127.0.0.1:{self.port}"
        self._log = open(log_path, "w")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(
            [sys.executable, str(_TESTS / "mavsdk_param_server.py"), str(self.port), *args],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._log,
            text=True,
        )
        line = self.proc.stdout.readline() if self.proc.stdout else ""
        if not line.startswith("READY"):
            self.stop()
            raise RuntimeError(f"param server did not start: {line!r}; see {log_path}")

    def dump(self) -> dict[str, float | int]:
        """The server's own view of its parameters (not through MAVLink)."""
        import json

        assert self.proc.stdin and self.proc.stdout
        self.proc.stdin.write("dump\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def stop(self) -> None:
        import subprocess

        if self.proc.poll() is None:
            try:
                if self.proc.stdin:
                    self.proc.stdin.write("quit\n")
                    self.proc.stdin.close()
                self.proc.wait(timeout=3)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()
        self._log.close()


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
    """Factory: ``udp_relay(server_port, **faults)`` starts a tests/udp_relay.py relay thread."""
    import sys

    sys.path.insert(0, str(_TESTS))
    from udp_relay import UdpRelay

    relays: list[UdpRelay] = []

    def start(server_port: int, **kw) -> UdpRelay:
        relay = UdpRelay(server_port, **kw).start()
        relays.append(relay)
        return relay

    yield start
    for relay in relays:
        relay.close()
    sys.path.remove(str(_TESTS))


# --- synthetic PX4 flights for the ULog reader, segmentation and analyze tests -------------------


def write_synthetic_flight(
    path: Path,
    *,
    duration_s: float = 30.0,
    offset_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    armed_s: tuple[float, float] | None = (1.0, 29.0),
    airborne_s: tuple[float, float] | None = (2.0, 28.0),
    att_error_deg: tuple[float, float, float] = (0.0, 0.0, 0.0),
    yaw_deg: float = 0.0,
    velocity_ned_m_s: tuple[float, float, float] = (0.1, -0.05, 0.0),
    setpoint_s: tuple[float, float] | None = None,
    omit: tuple[str, ...] = (),
    extra: tuple = (),
    nav_states: tuple[tuple[float, int], ...] = ((0.0, 2), (10.0, 14)),
    seed: int = 0,
) -> Path:
    """A PX4-v1.16-like flight written with quadtune's ULog writer.

    The setpoint moves linearly (``velocity_ned_m_s``, from (1, 2, -3) m) and the position is the
    setpoint plus ``offset_ned_m`` at every local-position sample (50 Hz), so the interpolated
    setpoint is exact. The attitude setpoint is the actual attitude plus ``att_error_deg``.
    States change at the given times; the log starts at 1 s boot time.
    """
    import numpy as np

    from quadtune.core.frames import quat_from_euler
    from quadtune.ulog.px4_msgs import topic
    from quadtune.ulog.writer import write_ulog

    rng = np.random.default_rng(seed)
    start = 1_000_000

    def ts(rate_hz: float, t0: float = 0.0, t1: float = duration_s) -> tuple:
        t = np.arange(t0, t1, 1.0 / rate_hz)
        return t, (start + np.round(t * 1e6)).astype(np.uint64)

    v = np.asarray(velocity_ned_m_s)
    p0 = np.array([1.0, 2.0, -3.0])
    topics = []
    t_sp, ts_sp = ts(10.0, *(setpoint_s or (0.0, duration_s)))
    sp = p0 + t_sp[:, None] * v
    topics.append(
        topic(
            "trajectory_setpoint",
            {"timestamp": ts_sp, "position": sp, "velocity": np.tile(v, (t_sp.size, 1))},
        )
    )
    t_pos, ts_pos = ts(50.0)
    pos = p0 + t_pos[:, None] * v + np.asarray(offset_ned_m)
    topics.append(
        topic(
            "vehicle_local_position",
            {
                "timestamp": ts_pos,
                "x": pos[:, 0],
                "y": pos[:, 1],
                "z": pos[:, 2],
                "vx": np.full(t_pos.size, v[0]),
                "vy": np.full(t_pos.size, v[1]),
                "vz": np.full(t_pos.size, v[2]),
                "xy_valid": np.ones(t_pos.size),
                "z_valid": np.ones(t_pos.size),
            },
        )
    )
    t_att, ts_att = ts(100.0)
    eul = np.column_stack(
        [0.01 * np.sin(t_att), 0.01 * np.cos(0.7 * t_att), np.full(t_att.size, np.radians(yaw_deg))]
    ) + rng.normal(0, 1e-4, (t_att.size, 3))
    eul_sp = eul + np.radians(att_error_deg)
    topics.append(topic("vehicle_attitude", {"timestamp": ts_att, "q": quat_from_euler(eul)}))
    topics.append(
        topic(
            "vehicle_attitude_setpoint",
            {
                "timestamp": ts_att,
                "q_d": quat_from_euler(eul_sp),
                "thrust_body": np.tile([0, 0, -0.5], (t_att.size, 1)),
            },
        )
    )
    t_fast, ts_fast = ts(200.0)
    topics.append(
        topic(
            "vehicle_angular_velocity",
            {"timestamp": ts_fast, "xyz": rng.normal(0, 0.01, (t_fast.size, 3))},
        )
    )
    topics.append(
        topic(
            "vehicle_thrust_setpoint",
            {
                "timestamp": ts_fast,
                "xyz": np.column_stack(
                    [
                        np.zeros(t_fast.size),
                        np.zeros(t_fast.size),
                        -0.5 + rng.normal(0, 0.002, t_fast.size),
                    ]
                ),
            },
        )
    )
    topics.append(
        topic(
            "vehicle_torque_setpoint",
            {
                "timestamp": ts_fast,
                "xyz": rng.normal(0, 0.001, (t_fast.size, 3)) + [0.002, -0.02, 0.0],
            },
        )
    )
    t_slow, ts_slow = ts(2.0)
    arm = np.ones(t_slow.size, np.uint8)
    if armed_s is not None:
        arm[(t_slow >= armed_s[0]) & (t_slow < armed_s[1])] = 2
    nav = np.zeros(t_slow.size, np.uint8)
    for t_change, value in nav_states:
        nav[t_slow >= t_change] = value
    topics.append(
        topic("vehicle_status", {"timestamp": ts_slow, "arming_state": arm, "nav_state": nav})
    )
    landed = np.ones(t_slow.size, np.uint8)
    if airborne_s is not None:
        landed[(t_slow >= airborne_s[0]) & (t_slow < airborne_s[1])] = 0
    topics.append(topic("vehicle_land_detected", {"timestamp": ts_slow, "landed": landed}))
    topics = [t for t in topics if t.name not in omit] + list(extra)
    write_ulog(
        path,
        topics,
        start_timestamp_us=start,
        info={"ver_sw_release": (1 << 24) | (16 << 16) | 255, "sys_name": "PX4"},
    )
    return path


@pytest.fixture
def synthetic_flight(tmp_path):
    """Factory: ``synthetic_flight(name="f.ulg", **options)`` writes a flight, returns its path."""

    def make(name: str = "flight.ulg", **options) -> Path:
        return write_synthetic_flight(tmp_path / name, **options)

    return make


# --- trim: a synthetic hover log and the closed verification loop (tests/test_trim_*.py) ----------


def write_trim_hover_log(path: Path, omit: tuple[str, ...] = (), duration_s: float = 20.0) -> Path:
    """A steady PX4-v1.16-like hover (armed, airborne, still, 50 Hz), minus the ``omit`` topics.

    The attitude reference is 0.01 rad above the actual pitch and the torque setpoint averages
    (0, 0.01, 0), so method A and method B both have a known answer.
    """
    import numpy as np

    from quadtune.core.frames import quat_from_euler
    from quadtune.ulog.px4_msgs import topic
    from quadtune.ulog.writer import write_ulog

    rng = np.random.default_rng(0)
    start = 1_000_000

    def stamps(rate_hz: float) -> tuple:
        t = np.arange(0.0, duration_s, 1.0 / rate_hz)
        return t, (start + np.round(t * 1e6)).astype(np.uint64)

    t50, ts50 = stamps(50.0)
    n = t50.size
    eul = rng.normal(0.0, 1e-3, (n, 3))
    topics = [
        topic(
            "vehicle_local_position",
            {"timestamp": ts50, "z": np.full(n, -1.0), "xy_valid": np.ones(n, np.uint8)},
        ),
        topic("vehicle_attitude", {"timestamp": ts50, "q": quat_from_euler(eul)}),
        topic(
            "vehicle_attitude_setpoint",
            {"timestamp": ts50, "q_d": quat_from_euler(eul + [0.0, 0.01, 0.0])},
        ),
        topic("vehicle_angular_velocity", {"timestamp": ts50, "xyz": rng.normal(0, 1e-3, (n, 3))}),
        topic("vehicle_thrust_setpoint", {"timestamp": ts50, "xyz": np.tile([0, 0, -0.4], (n, 1))}),
        topic(
            "vehicle_torque_setpoint",
            {"timestamp": ts50, "xyz": rng.normal(0, 1e-3, (n, 3)) + [0.0, 0.01, 0.0]},
        ),
    ]
    t2, ts2 = stamps(2.0)
    topics.append(
        topic("vehicle_status", {"timestamp": ts2, "arming_state": np.full(t2.size, 2, np.uint8)})
    )
    topics.append(topic("vehicle_land_detected", {"timestamp": ts2}))
    topics = [t for t in topics if t.name not in omit]
    write_ulog(path, topics, start_timestamp_us=start, info={"sys_name": "PX4"})
    return path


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
