"""load_flight on every shared PX4 sample, on broken files and on synthetic edge cases."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from helpers.samples import APPENDED, BENCH, V18, V19, V115, V116
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pyulog import ULog

from quadtune.core.errors import (
    CorruptLogError,
    LogError,
    MissingTopicError,
    NotAULogError,
    QuadtuneError,
)
from quadtune.ulog.px4_msgs import topic
from quadtune.ulog.reader import ANALYSIS_TOPICS, load_flight

# signal -> expected source per file: the field variant each PX4 version logs
SOURCES = {
    V116: {
        "torque_sp_norm": "vehicle_torque_setpoint[0].xyz[0..2]",
        "thrust_sp_norm": "vehicle_thrust_setpoint[0].xyz[2]",
        "setpoint_pos_ned_m": "trajectory_setpoint[0].position[0..2]",
        "omega_frd_rad_s": "vehicle_angular_velocity[0].xyz[0..2]",
    },
    V115: {"setpoint_pos_ned_m": "trajectory_setpoint[0].position[0..2]"},
    V18: {
        "torque_sp_norm": "actuator_controls_0[0].control[0..2]",
        "thrust_sp_norm": "actuator_controls_0[0].-control[3]",
        "setpoint_pos_ned_m": "vehicle_local_position_setpoint[0].x,y,z",
        "omega_frd_rad_s": "vehicle_attitude[0].rollspeed,pitchspeed,yawspeed",
    },
    V19: {
        "setpoint_pos_ned_m": "trajectory_setpoint[0].x,y,z",
        "torque_sp_norm": "actuator_controls_0[0].control[0..2]",
    },
    BENCH: {"thrust_sp_norm": "actuator_controls_0[0].-control[3]", "landed": None},
}


@pytest.mark.parametrize("name", sorted(SOURCES))
def test_each_version_reads_its_field_variant(ulog_samples, name):
    log = load_flight(ulog_samples / name)
    for signal, source in SOURCES[name].items():
        assert log.sources.get(signal) == source, signal
    # float64 values equal pyulog's float32 exactly
    raw = ULog(str(ulog_samples / name), ["vehicle_local_position"]).get_dataset(
        "vehicle_local_position"
    )
    np.testing.assert_array_equal(log.pos_ned_m.values[:, 0], raw.data["x"].astype(np.float64))


def test_version_and_quaternion_shapes(ulog_samples):
    log = load_flight(ulog_samples / V116)
    assert log.px4_version == "v1.16.0"
    assert log.q_att.values.shape == (1247, 4)
    assert log.q_sp.values.shape == (1247, 4)
    assert log.thrust_sp_norm.values.shape == (3115,)
    # the README: mean thrust z about -0.22 in the long hover (negative up)
    t = log.thrust_sp_norm.t_s
    assert np.mean(log.thrust_sp_norm.values[(t > 19.4) & (t < 53.3)]) == pytest.approx(
        -0.22, abs=0.01
    )
    assert not log.truncated and not log.corrupt and log.warnings == ()


def test_old_scalar_thrust_is_negated_to_body_z(ulog_samples):
    log = load_flight(ulog_samples / V18)
    t = log.thrust_sp_norm.t_s
    # the README: thrust 0.56 in the hover 20.6-59.6 s (control[3], positive up, as logged)
    assert np.mean(log.thrust_sp_norm.values[(t > 20.6) & (t < 59.6)]) == pytest.approx(
        -0.56, abs=0.01
    )


def test_samples_before_the_header_start_do_not_wrap(ulog_samples):
    log = load_flight(ulog_samples / V116)
    # the first vehicle_status sample comes 3.7 ms before start_timestamp
    assert -0.01 < log.arming_state.t_s[0] < 0
    assert log.duration_s == pytest.approx(62.3, abs=0.1)


def test_appended_data_and_dropouts_are_read_with_a_warning(ulog_samples):
    app = load_flight(ulog_samples / APPENDED)
    assert len(app.pos_ned_m) == 95
    assert any("appended data" in w for w in app.warnings)
    bench = load_flight(ulog_samples / BENCH)
    assert any("4 logging dropouts" in w for w in bench.warnings)
    assert len(bench.pos_ned_m) == 678


def test_not_a_ulog(ulog_samples, tmp_path):
    path = ulog_samples / "bad_input" / "not_a_ulog.ulg"
    with pytest.raises(NotAULogError, match="not a ULog") as exc:
        load_flight(path)
    assert str(path) in str(exc.value) and "\n" not in str(exc.value)
    empty = tmp_path / "empty.ulg"
    empty.write_bytes(b"")
    with pytest.raises(NotAULogError, match="0 bytes"):
        load_flight(empty)


def test_missing_file_is_a_log_error(tmp_path):
    with pytest.raises(LogError, match="no such file"):
        load_flight(tmp_path / "nope.ulg")


def test_header_only_is_corrupt_no_data(ulog_samples):
    with pytest.raises(CorruptLogError, match="no data"):
        load_flight(ulog_samples / "bad_input" / "header_only_200_bytes.ulg")


def test_truncated_file_is_usable_with_a_warning(ulog_samples):
    log = load_flight(ulog_samples / "bad_input" / "truncated_mid_message.ulg")
    assert log.truncated and not log.corrupt
    assert len(log.pos_ned_m) == 429  # as the README counts
    assert any("truncated" in w for w in log.warnings)


def test_corrupted_file_keeps_the_valid_part(ulog_samples):
    path = ulog_samples / "bad_input" / "garbage_bytes_injected.ulg"
    log = load_flight(path, topics=(*ANALYSIS_TOPICS, "sensor_combined"))
    assert log.corrupt
    assert any("corrupted" in w for w in log.warnings)
    # the one sensor_combined sample at 1.37e18 us is absurd and dropped, with a count
    assert any("sensor_combined: dropped 1 sample(s) with absurd" in w for w in log.warnings)
    assert log.duration_s < 100


def test_good_logs_have_no_pyulog_output_on_stdout(ulog_samples, capsys):
    load_flight(ulog_samples / "bad_input" / "garbage_bytes_injected.ulg")
    assert capsys.readouterr().out == ""  # pyulog's print() is captured into warnings


def _position(t_us: np.ndarray, multi_id: int = 0, x: float = 0.0):
    n = t_us.size
    return topic(
        "vehicle_local_position",
        {"timestamp": t_us, "x": np.full(n, x), "y": np.zeros(n), "z": np.full(n, -1.0)},
        multi_id=multi_id,
    )


def test_missing_position_topic_names_it(tmp_path):
    from quadtune.ulog.writer import write_ulog

    path = tmp_path / "att_only.ulg"
    t = np.arange(10, dtype=np.uint64) * 10_000
    write_ulog(path, [topic("vehicle_attitude", {"timestamp": t})], start_timestamp_us=0)
    with pytest.raises(MissingTopicError, match="'vehicle_local_position' is missing") as exc:
        load_flight(path)
    assert exc.value.exit_code == 6


def test_multi_instance_default_and_chosen(tmp_path):
    from quadtune.ulog.writer import write_ulog

    path = tmp_path / "multi.ulg"
    t = np.arange(20, dtype=np.uint64) * 100_000
    write_ulog(path, [_position(t, 0, 1.0), _position(t, 1, 5.0)], start_timestamp_us=0)
    log = load_flight(path)
    assert log.instances["vehicle_local_position"] == (0, (0, 1))
    assert log.pos_ned_m.values[0, 0] == 1.0
    assert any("instances (0, 1); using 0" in w for w in log.warnings)
    one = load_flight(path, instances={"vehicle_local_position": 1})
    assert one.pos_ned_m.values[0, 0] == 5.0
    assert one.pos_ned_m.source.startswith("vehicle_local_position[1]")
    with pytest.raises(MissingTopicError, match="no instance 3"):
        load_flight(path, instances={"vehicle_local_position": 3})


def test_only_instance_one_is_used_by_default(tmp_path):
    from quadtune.ulog.writer import write_ulog

    path = tmp_path / "one.ulg"
    t = np.arange(20, dtype=np.uint64) * 100_000
    write_ulog(path, [_position(t, 1, 5.0)], start_timestamp_us=0)
    log = load_flight(path)
    assert log.instances["vehicle_local_position"] == (1, (1,))
    assert log.pos_ned_m.values[0, 0] == 5.0


def test_unknown_incompatible_flag_is_corrupt(tmp_path):
    from quadtune.ulog.writer import write_ulog

    path = tmp_path / "flags.ulg"
    write_ulog(path, [_position(np.arange(5, dtype=np.uint64))], start_timestamp_us=0)
    raw = bytearray(path.read_bytes())
    assert raw[18] == ord("B")  # the flag-bits message follows the 16-byte header
    raw[19 + 8] = 0x02  # incompat_flags[0]: only bit 0 (appended data) is defined
    path.write_bytes(bytes(raw))
    with pytest.raises(CorruptLogError, match="incompatible"):
        load_flight(path)


def test_absurd_and_non_monotonic_timestamps_are_dropped_and_counted(tmp_path):
    from quadtune.ulog.writer import write_ulog

    path = tmp_path / "times.ulg"
    t = (np.arange(100, dtype=np.uint64) * 100_000).astype(np.uint64)
    t[-1] = np.uint64(1_370_000_000_000_000_000)  # the garbage file's absurd value
    write_ulog(path, [_position(t)], start_timestamp_us=0)
    # make sample 50 go backwards by patching its timestamp in the file (the writer refuses it)
    raw = bytearray(path.read_bytes())
    old = struct.pack("<Q", 50 * 100_000)
    i = raw.find(old)
    raw[i : i + 8] = struct.pack("<Q", 10 * 100_000 + 5)
    path.write_bytes(bytes(raw))
    log = load_flight(path)
    assert len(log.pos_ned_m) == 98
    assert np.all(np.diff(log.pos_ned_m.t_s) > 0)
    assert any("dropped 1 sample(s) with absurd timestamps" in w for w in log.warnings)
    assert any("dropped 1 non-monotonic" in w for w in log.warnings)


def _synthetic_bytes(tmp_path) -> bytes:
    from helpers import flights

    return flights.write_synthetic_flight(tmp_path / "s.ulg", duration_s=3.0).read_bytes()


@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(cut=st.floats(0.0, 1.0), flips=st.lists(st.integers(0, 10**9), max_size=12))
def test_property_damaged_files_never_crash(tmp_path, cut, flips):
    """Any truncation or byte garbage gives a FlightLog or a QuadtuneError, nothing else."""
    data = bytearray(_synthetic_bytes(tmp_path))
    for f in flips:
        data[16 + f % (len(data) - 16)] = f % 256
    data = data[: max(1, int(cut * len(data)))]
    path = tmp_path / "damaged.ulg"
    path.write_bytes(bytes(data))
    try:
        log = load_flight(path)
    except QuadtuneError as exc:
        assert "\n" not in str(exc)
        return
    assert len(log.pos_ned_m) > 0


def _boundaries(data: bytes) -> set[int]:
    """Message boundaries of a complete ULog, walked from the 16-byte file header."""
    pos, out = 16, {16}
    while pos < len(data):
        pos += 3 + int.from_bytes(data[pos : pos + 2], "little")
        out.add(pos)
    assert pos == len(data)
    return out


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(frac=st.floats(0.5, 1.0))
def test_property_truncated_iff_cut_inside_a_message(tmp_path, frac):
    data = _synthetic_bytes(tmp_path)
    cut = int(frac * len(data))
    path = tmp_path / "cut.ulg"
    path.write_bytes(data[:cut])
    assert load_flight(path).truncated == (cut not in _boundaries(data))


def test_cut_inside_a_message_is_detected(tmp_path):
    data = _synthetic_bytes(tmp_path)
    whole = tmp_path / "whole.ulg"
    whole.write_bytes(data)
    assert not load_flight(whole).truncated
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(data[: len(data) - 5])  # the last message is longer than 5 bytes
    log = load_flight(cut)
    assert log.truncated
