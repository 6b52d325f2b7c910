"""Parameter protocol and .params files, on the in-memory fake link (fast, no sockets)."""

from __future__ import annotations

import math
import struct

import pytest
from helpers.fake_link import FakeLink, FakeParam, FakeVehicle
from helpers.timing import scaled_s
from hypothesis import given, settings
from hypothesis import strategies as st

from quadtune.core.errors import ConfigError, LinkTimeout
from quadtune.mavlink import paramfile
from quadtune.mavlink.link import Heartbeat, ParamValue
from quadtune.mavlink.params import (
    INT32,
    REAL32,
    connect,
    decode,
    encode,
    fetch_all,
    float32_repr,
    read_param,
    same_value,
    set_param,
    wait_heartbeat,
)

int32s = st.integers(-(2**31), 2**31 - 1)
float32s = st.floats(width=32, allow_nan=False)


def vehicle(n: int = 20, **kw) -> FakeVehicle:
    params = {f"P{i:02d}": FakeParam(encode(float(i), REAL32), REAL32) for i in range(n)}
    params["IDIR"] = FakeParam(encode(-1, INT32), INT32)
    return FakeVehicle(params, **kw)


def session(v: FakeVehicle, timeout_s: float = 0.5):
    s = connect(FakeLink(v), timeout_s)
    s.retry_s, s.retry_fixed = 0.01, True  # the fake never waits; keep re-sends cheap
    return s


# --- encoding ------------------------------------------------------------------------------------


@settings(deadline=None)  # a loaded CI machine must not turn slowness into failure
@given(int32s)
def test_int32_bytewise_round_trip_every_bit_pattern(i):
    raw = encode(i, INT32)
    assert raw == struct.pack("<i", i)  # bytewise, not float(i)
    assert decode(raw, INT32) == i


def test_int32_signalling_nan_patterns_survive_as_raw_bytes():
    # 0x7F800001 is a float32 signalling NaN; a trip through a Python float quiets it to
    # 0x7FC00001 and the vehicle would store another integer. Raw bytes keep it exact.
    i = 0x7F800001
    via_float = struct.unpack("<i", struct.pack("<f", struct.unpack("<f", encode(i, INT32))[0]))
    assert via_float[0] != i  # the hazard is real on this platform
    assert decode(encode(i, INT32), INT32) == i


def test_int32_cast_is_not_what_px4_expects():
    # The naive encoding, float(1), has bits 0x3F800000, which PX4 reads as 1065353216.
    assert decode(struct.pack("<f", 1.0), INT32) == 1065353216
    assert encode(1, INT32) == b"\x01\x00\x00\x00"


@settings(deadline=None)
@given(float32s)
def test_real32_round_trip(f):
    assert decode(encode(f, REAL32), REAL32) == f


@settings(deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False, min_value=-1e30, max_value=1e30))
def test_float32_aware_equality(x):
    stored = decode(encode(x, REAL32), REAL32)
    assert same_value(stored, x, REAL32)  # equal after float32 rounding: unchanged
    nxt = math.nextafter(stored, math.inf)
    bigger = decode(encode(nxt, REAL32), REAL32)
    if bigger == stored:  # nextafter in float64 rounds back: step one float32 ulp instead
        bits = struct.unpack("<I", encode(stored, REAL32))[0]
        bigger = struct.unpack("<f", struct.pack("<I", bits + 1))[0]
    if math.isfinite(bigger) and bigger != stored:
        assert not same_value(stored, bigger, REAL32)


def test_float32_repr_is_shortest_round_trip():
    assert float32_repr(0.1, REAL32) == 0.1
    assert float32_repr(2.06, REAL32) == 2.06
    assert decode(encode(float32_repr(1 / 3, REAL32), REAL32), REAL32) == decode(
        encode(1 / 3, REAL32), REAL32
    )


def test_encode_rejects_what_does_not_fit():
    with pytest.raises(ConfigError, match="INT32"):
        encode(2**31, INT32)
    with pytest.raises(ConfigError, match="integer"):
        encode(1.5, INT32)
    with pytest.raises(ConfigError, match="float32"):
        encode(1e300, REAL32)


# --- .params files -------------------------------------------------------------------------------

names = st.text("ABCDEFGHIJKLMNOPQRSTUVWXYZ_0123456789", min_size=1, max_size=16)
entries = st.lists(
    st.one_of(
        st.builds(lambda n, v: paramfile.ParamEntry(1, 1, n, v, REAL32), names, float32s),
        st.builds(lambda n, v: paramfile.ParamEntry(1, 1, n, v, INT32), names, int32s),
    ),
    unique_by=lambda e: e.name,
    max_size=30,
)


@settings(deadline=None)
@given(entries)
def test_params_file_round_trip(es):
    back = paramfile.loads(paramfile.dumps(es, header="header\n"))
    assert [(e.name, e.param_type) for e in back] == [(e.name, e.param_type) for e in es]
    for a, b in zip(back, es, strict=True):
        assert same_value(a.value, b.value, b.param_type)
        assert encode(a.value, a.param_type) == encode(b.value, b.param_type)  # bit-exact


def test_params_file_reads_qgc_format():
    text = (
        "# Onboard parameters for Vehicle 1\n#\n# Vehicle-Id Component-Id Name Value Type\n"
        "1\t1\tMPC_THR_HOVER\t0.500000000000000000\t9\n1\t1\tSYS_AUTOSTART\t4001\t6\n"
    )
    es = paramfile.loads(text)
    assert es == [
        paramfile.ParamEntry(1, 1, "MPC_THR_HOVER", 0.5, REAL32),
        paramfile.ParamEntry(1, 1, "SYS_AUTOSTART", 4001, INT32),
    ]


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (b"1\t1\tA\t1.0\n", r"f\.params:1: expected 5 fields"),
        (b"1\t1\tA\tone\t9\n", r"f\.params:1: A: expected a number, found 'one'"),
        (b"1\t1\tA\t1.5\t6\n", "expected an integer"),
        (b"x\t1\tA\t1.0\t9\n", "vehicle id, component id and type as integers 0..255"),
        (b"1\t1\tA\t1.0\t42\n", "MAV_PARAM_TYPE"),
        (b"1\t1\tTHIS_NAME_IS_TOO_LONG\t1.0\t9\n", "1..16"),
        (b"1\t1\tA\t1.0\t9\n1\t1\tA\t2.0\t9\n", r":2: A appears twice"),
        # what export cannot write
        (b"1\t1\tTRJ\0K\t1.0\t9\n", "control character"),
        (b"1\t1\tA\t1.0\t9\n" + b"#" * 5000 + b"\n", ":2: line of 5000 characters"),
        (b"1\t1\tA\t1_0\t9\n", "expected a number, found '1_0'"),
        (b"1\t1\tA\tinfinity\t9\n", "expected a number"),
        (b"1\t1\tA\t0x10\t6\n", "expected an integer"),
        (b"1\t1\tA\xc3\xa9\t1.0\t9\n", "printable ASCII"),
        (b"1\t1\tA\t1.0\t9\n\xff\n", r"not UTF-8 text \(byte 0xff at offset 12, line 2\)"),
        (b"1\t999\tA\t1.0\t9\n", "integers 0..255"),
    ],
)
def test_malformed_params_file_names_file_line_and_problem(tmp_path, data, match):
    p = tmp_path / "f.params"
    p.write_bytes(data)
    with pytest.raises(ConfigError, match=match):
        paramfile.read(p)


def test_backup_path_is_timestamped_and_never_overwrites(tmp_path):
    cfg = tmp_path / "thesis.yaml"
    a = paramfile.backup_path(cfg)
    assert a.parent == tmp_path and a.name.startswith("thesis.backup-") and a.suffix == ".params"
    a.write_text("x")
    b = paramfile.backup_path(cfg)
    assert b != a and not b.exists()


# --- the protocol on the fake link ---------------------------------------------------------------


def test_heartbeat_picks_the_autopilot_not_a_gcs():
    link = FakeLink(vehicle(system=42, component=1), first_heartbeat_s=0.05)
    link.deliver(Heartbeat(255, 190, 6, 8, 0))  # another ground station, heard first
    hb = wait_heartbeat(link, 0.5)
    assert (hb.system, hb.component) == (42, 1)


def test_no_heartbeat_is_a_timeout():
    class Silent(FakeLink):
        def recv(self, timeout_s):
            return None

    with pytest.raises(LinkTimeout, match="no vehicle HEARTBEAT within 0.2 s"):
        wait_heartbeat(Silent(vehicle()), 0.2)


def test_fetch_all_skips_hash_check_and_survives_loss_and_duplicates():
    v = vehicle(60, drop=0.3, duplicate=0.3, seed=3)
    got = fetch_all(session(v))
    assert "_HASH_CHECK" not in got
    assert set(got) == set(v.params)
    assert decode(got["IDIR"].raw, INT32) == -1


def test_fetch_all_rerequests_only_missing_indices():
    v = vehicle(30, drop=0.2, seed=1)
    link = FakeLink(v)
    s = connect(link, scaled_s(0.5))
    s.retry_s, s.retry_fixed = 0.01, True
    fetch_all(s)
    reads = [kw["index"] for kind, kw in link.sent if kind == "read"]
    assert reads, "with 20 % loss some indices must have been re-requested"
    assert len(reads) < 30  # by index, not the whole list again


def test_fetch_all_out_of_order():
    class Reversed(FakeLink):
        def request_list(self, system, component):
            for m in reversed(self.vehicle.handle("list", system, component)):
                self.deliver(m)

    v = vehicle(10)
    assert set(fetch_all(session_of(Reversed(v)))) == set(v.params)


def session_of(link):
    s = connect(link, scaled_s(0.5))
    s.retry_s, s.retry_fixed = 0.01, True
    return s


def test_set_param_confirmed_only_by_same_name_and_value():
    class Noisy(FakeLink):
        """Before the real echo: an unrelated PARAM_VALUE and a stale one with the old value."""

        def send_set(self, system, component, name, raw, param_type):
            old = self.vehicle.value_msg(name)
            self.deliver(self.vehicle.value_msg("P00"))
            self.deliver(old)
            self.deliver(ParamValue(name, raw, param_type, 1, 0, 9, 9))  # other system
            super().send_set(system, component, name, raw, param_type)

    v = vehicle(5)
    s = session_of(Noisy(v))
    pv = set_param(s, "P03", 7.25, REAL32)
    assert decode(pv.raw, REAL32) == 7.25 and (pv.system, pv.component) == (1, 1)
    assert s.stats["ignored"] >= 2


def test_set_param_wrong_target_or_type_times_out():
    v = vehicle(3)
    s = session(v, timeout_s=0.1)
    with pytest.raises(LinkTimeout, match="write P01"):
        set_param(s, "P01", 3, INT32)  # the vehicle ignores a wrong type, as MAVSDK does
    assert decode(v.params["P01"].raw, REAL32) == 1.0


def test_set_param_retries_through_loss():
    v = vehicle(5, drop=0.5, seed=7)
    s = session(v)
    for i in range(5):
        set_param(s, f"P0{i}", 10.0 + i, REAL32)
    assert all(decode(v.params[f"P0{i}"].raw, REAL32) == 10.0 + i for i in range(5))
    assert s.stats["resent"] > 0


def test_read_param_and_int32_on_the_wire():
    v = vehicle(3)
    s = session(v)
    set_param(s, "IDIR", 1, INT32)
    assert v.params["IDIR"].raw == b"\x01\x00\x00\x00"
    assert decode(read_param(s, "IDIR").raw, INT32) == 1
