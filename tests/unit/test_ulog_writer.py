"""Round trips of quadtune's ULog writer through pyulog and its command-line tools."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers.timing import scaled_s
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from pyulog import ULog

from quadtune.core.errors import LogError
from quadtune.ulog.px4_msgs import PX4_TOPICS, topic
from quadtune.ulog.writer import ULOG_TYPES, TopicData, flat_names, write_ulog

START_US = 1_000_000


def _flight(n: int = 500) -> list[TopicData]:
    """A small PX4-like log: local position at 50 Hz and attitude at 100 Hz."""
    rng = np.random.default_rng(1)
    t_pos = START_US + np.arange(n, dtype=np.uint64) * 20_000
    t_att = START_US + 5_000 + np.arange(2 * n, dtype=np.uint64) * 10_000
    q = rng.normal(size=(2 * n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return [
        topic(
            "vehicle_local_position",
            {
                "timestamp": t_pos,
                "x": rng.normal(size=n),
                "y": rng.normal(size=n),
                "z": -1 - rng.random(n),
                "xy_valid": np.ones(n, bool),
                "vx": rng.normal(size=n),
            },
        ),
        topic("vehicle_attitude", {"timestamp": t_att, "q": q}),
        topic(
            "vehicle_status",
            {
                "timestamp": t_pos[::50],
                "arming_state": np.full(n // 50, 2, np.uint8),
                "nav_state": np.full(n // 50, 14, np.uint8),
            },
        ),
    ]


@pytest.fixture
def flight_log(tmp_path):
    path = tmp_path / "flight.ulg"
    topics = _flight()
    write_ulog(
        path,
        topics,
        start_timestamp_us=START_US,
        info={"sys_name": "quadtune", "ver_sw_release": (1 << 24) | (16 << 16) | 255, "k_f": 2.06},
        parameters={"MC_ROLLRATE_P": 0.15, "SYS_AUTOSTART": 4001},
        logged_messages=[(START_US + 3_000_000, 6, "hover start"), (START_US, 4, "sim start")],
    )
    return path, topics


def test_round_trip_values_are_identical(flight_log):
    path, topics = flight_log
    u = ULog(str(path))
    assert u.start_timestamp == START_US
    assert not u.file_corruption
    for t in topics:
        d = u.get_dataset(t.name, t.multi_id).data
        for col, base in flat_names(t.fields):
            want = np.asarray(t.columns[col])
            want = (want != 0) if base == "bool" else want.astype(ULOG_TYPES[base])
            # exact: values are stored as the ULog type, so float32 round trips bit for bit
            np.testing.assert_array_equal(d[col], want, err_msg=f"{t.name}.{col}")
    ts = u.get_dataset("vehicle_local_position").data["timestamp"]
    assert ts.dtype == np.uint64


def test_info_params_and_logged_messages(flight_log):
    path, _ = flight_log
    u = ULog(str(path))
    assert u.msg_info_dict["sys_name"] == "quadtune"
    assert u.get_version_info_str() == "v1.16.0"
    assert u.msg_info_dict["k_f"] == 2.06
    assert u.initial_parameters["SYS_AUTOSTART"] == 4001
    assert u.initial_parameters["MC_ROLLRATE_P"] == pytest.approx(0.15, rel=1e-7)  # float32
    msgs = [(m.timestamp, m.log_level_str(), m.message) for m in u.logged_messages]
    assert msgs == [
        (START_US, "WARNING", "sim start"),
        (START_US + 3_000_000, "INFO", "hover start"),
    ]


def test_stream_is_ordered_by_timestamp(flight_log):
    """Data messages interleave across topics in timestamp order, as PX4's logger writes them."""
    path, _ = flight_log
    raw = path.read_bytes()
    pos, stamps = 16, []
    while pos < len(raw):
        size, kind = int.from_bytes(raw[pos : pos + 2], "little"), raw[pos + 2]
        if kind == ord("D"):
            stamps.append(int.from_bytes(raw[pos + 5 : pos + 13], "little"))
        pos += 3 + size
    assert pos == len(raw)
    assert len(stamps) == 500 + 1000 + 10
    assert stamps == sorted(stamps)


@pytest.mark.parametrize("tool", ["ulog_info", "ulog_params"])
def test_pyulog_command_line_tools_read_it(flight_log, tool):
    path, _ = flight_log
    # the console script beside this interpreter (an unactivated venv), else on PATH
    beside = Path(sys.executable).parent / tool
    exe = str(beside) if beside.is_file() else shutil.which(tool)
    assert exe is not None, f"pyulog's {tool} is not installed beside {sys.executable}"
    cmd = [exe, str(path)]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=scaled_s(60.0))
    assert out.returncode == 0, out.stderr
    expected = "MC_ROLLRATE_P" if tool == "ulog_params" else "vehicle_local_position"
    assert expected in out.stdout


def test_px4_field_lists_match_a_real_v116_log(ulog_samples):
    """Names and types equal what PX4 v1.16 logged (order aside: the logger sorts by size);
    SIH's ground-truth topics, which a real vehicle does not log, as PX4 SITL's SIH logs them
    (tests/data/px4_sih, PX4 a70a5583931d)."""
    real = ULog(
        str(ulog_samples / "px4v1.16_real_quad_offboard_hover_gps_interference.ulg"),
        message_name_filter_list=[],
    )
    sih = ULog(
        str(Path(__file__).resolve().parents[1] / "data" / "px4_sih" / "sih_circle_v0p3.ulg"),
        message_name_filter_list=[],
    )
    for name, fields in PX4_TOPICS.items():
        log = real if name in real.message_formats else sih
        logged = {
            (t if n == 0 else f"{t}[{n}]", f)
            for t, n, f in log.message_formats[name].fields
            if not f.startswith("_padding")
        }
        assert set(fields) == logged, name


def test_topic_fills_missing_columns():
    t = topic("trajectory_setpoint", {"timestamp": np.array([1, 2]), "position": np.ones((2, 3))})
    assert np.all(np.isnan(t.columns["velocity[0]"]))
    np.testing.assert_array_equal(t.columns["position[2]"], [1.0, 1.0])
    a = topic("vehicle_attitude", {"timestamp": np.array([5, 6])})
    np.testing.assert_array_equal(a.columns["timestamp_sample"], [5, 6])
    assert a.columns["q[0]"].tolist() == [0.0, 0.0]
    with pytest.raises(LogError, match="unknown column"):
        topic("vehicle_attitude", {"timestamp": np.array([1]), "quat": np.ones(1)})


def _bad_topic(**changes) -> TopicData:
    cols = {"timestamp": np.array([1, 2, 3], np.uint64), "v": np.array([0.0, 1.0, 2.0])}
    kw = {"name": "t", "fields": (("uint64_t", "timestamp"), ("float", "v")), "columns": cols}
    kw.update(changes)
    return TopicData(**kw)


@pytest.mark.parametrize(
    ("topic_data", "message"),
    [
        (_bad_topic(columns={"timestamp": np.array([1, 2, 3])}), "no column for field"),
        (_bad_topic(columns={"timestamp": np.array([1, 2, 3]), "v": np.ones(2)}), "shape"),
        (_bad_topic(columns={"timestamp": np.array([1, 3, 2]), "v": np.ones(3)}), "non-decreasing"),
        (_bad_topic(fields=(("float", "v"),)), "first field"),
        (_bad_topic(fields=(("uint64_t", "timestamp"), ("float16", "v"))), "unsupported"),
        (
            _bad_topic(
                fields=(("uint64_t", "timestamp"), ("uint8_t", "v")),
                columns={"timestamp": np.array([1, 2, 3]), "v": np.array([0, 1, 300])},
            ),
            "do not fit uint8_t",
        ),
    ],
)
def test_invalid_topics_raise_log_error(tmp_path, topic_data, message):
    path = tmp_path / "bad.ulg"
    with pytest.raises(LogError, match=message):
        write_ulog(path, [topic_data], start_timestamp_us=0)
    assert not path.exists()
    assert list(tmp_path.iterdir()) == []  # no temporary file left behind


def test_write_is_atomic_on_error(tmp_path, flight_log):
    path, topics = flight_log
    before = path.read_bytes()
    with pytest.raises(LogError):
        write_ulog(path, [*topics, _bad_topic(fields=(("float", "v"),))], start_timestamp_us=0)
    assert path.read_bytes() == before


_SCALARS = ["int8_t", "uint8_t", "int16_t", "uint16_t", "int32_t", "uint32_t", "int64_t",
            "uint64_t", "float", "double", "bool"]  # fmt: skip


@st.composite
def _random_topics(draw):
    topics = []
    for k in range(draw(st.integers(1, 3))):
        n = draw(st.integers(0, 30))
        fields = [("uint64_t", "timestamp")]
        for j in range(draw(st.integers(0, 4))):
            base = draw(st.sampled_from(_SCALARS))
            count = draw(st.sampled_from([None, 1, 3]))
            fields.append((base if count is None else f"{base}[{count}]", f"f{j}"))
        gaps = draw(hnp.arrays(np.uint64, n, elements=st.integers(0, 10**6)))
        cols = {"timestamp": np.cumsum(gaps, dtype=np.uint64) + np.uint64(10**12)}
        for col, base in flat_names(fields[1:]):
            dt = np.dtype(ULOG_TYPES[base])
            if base == "bool":
                elements = st.booleans()
            elif dt.kind == "f":
                elements = st.floats(width=dt.itemsize * 8, allow_nan=True)
            else:
                elements = st.integers(int(np.iinfo(dt).min), int(np.iinfo(dt).max))
            cols[col] = draw(hnp.arrays(np.bool_ if base == "bool" else dt, n, elements=elements))
        multi = draw(st.integers(0, 2))
        topics.append(TopicData(f"topic_{k}", tuple(fields), cols, multi_id=multi))
    return topics


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(_random_topics())
def test_property_round_trip(tmp_path, topics):
    path = tmp_path / "p.ulg"
    write_ulog(path, topics, start_timestamp_us=10**12)
    u = ULog(str(path))
    assert not u.file_corruption
    got = {(d.name, d.multi_id): d.data for d in u.data_list}
    for t in topics:
        n = len(t.columns["timestamp"])
        if n == 0:
            assert (t.name, t.multi_id) not in got  # pyulog drops topics without samples
            continue
        d = got[(t.name, t.multi_id)]
        for col, base in flat_names(t.fields):
            want = np.asarray(t.columns[col])
            if base == "bool":
                want = want.astype(np.int8)
            np.testing.assert_array_equal(d[col], want, err_msg=f"{t.name}.{col}")


def test_written_file_has_the_usual_permissions(flight_log):
    import os
    import stat

    path, _ = flight_log
    mask = os.umask(0)
    os.umask(mask)
    # the temporary file of the atomic write is 0600; the result must look like open() made it
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask
