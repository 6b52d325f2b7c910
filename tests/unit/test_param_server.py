"""The parameter server's protocol logic, message by message (no sockets)."""

from __future__ import annotations

import math
import struct

import pytest

from quadtune.mavlink.param_server import (
    HASH_INDEX,
    ListRequest,
    ParamServer,
    ReadRequest,
    SetRequest,
    range_validator,
)
from quadtune.mavlink.params import HASH_CHECK, INT32, REAL32, decode, encode

TABLE = {
    "MC_ROLL_P": (REAL32, 6.5),
    "COM_OF_LOSS_T": (REAL32, 1.0),
    "SYS_AUTOSTART": (INT32, 10016),
}


def server(**kw) -> ParamServer:
    return ParamServer(TABLE, **kw)


def test_list_is_paced_hash_first_then_in_index_order():
    s = server(rate_hz=100.0)  # 10 ms per message
    assert s.handle(ListRequest(1, 1), 0.0) == []  # the list only starts the stream
    first = s.due(0.0)
    assert [m.name for m in first] == [HASH_CHECK]
    assert first[0].index == HASH_INDEX and first[0].param_type == INT32 and first[0].count == 3
    assert [m.name for m in s.due(0.015)] == ["MC_ROLL_P"]  # 1 + floor(1.5) = 2 due by 15 ms
    rest = s.due(1.0)
    assert [(m.name, m.index) for m in rest] == [("COM_OF_LOSS_T", 1), ("SYS_AUTOSTART", 2)]
    assert not s.listing and s.due(2.0) == []


def test_hash_changes_with_a_value():
    s = server()
    h0 = s.hash_msg().raw
    s.set_local("MC_ROLL_P", 4.0)
    assert s.hash_msg().raw != h0


def test_read_by_name_and_index_and_unknown_gets_nothing():
    s = server()
    assert s.handle(ReadRequest(1, 1, "COM_OF_LOSS_T"), 0)[0].index == 1
    pv = s.handle(ReadRequest(1, 1, "", 2), 0)[0]
    assert pv.name == "SYS_AUTOSTART" and decode(pv.raw, INT32) == 10016
    assert s.handle(ReadRequest(1, 1, "NO_SUCH"), 0) == []
    assert s.handle(ReadRequest(1, 1, "", 3), 0) == []


def test_targets_exact_system_and_own_or_all_components():
    s = server(component=1)
    assert s.handle(ReadRequest(1, 0, "MC_ROLL_P"), 0)  # MAV_COMP_ID_ALL, as PX4 accepts
    assert s.handle(ReadRequest(2, 1, "MC_ROLL_P"), 0) == []
    assert s.handle(ReadRequest(1, 191, "MC_ROLL_P"), 0) == []
    s.handle(ListRequest(0, 0), 0)
    assert s.due(10.0) == []


def test_set_stores_echoes_and_calls_back():
    seen = []
    s = server(on_change=lambda n, old, new: seen.append((n, old, new)))
    (pv,) = s.handle(SetRequest(1, 1, "MC_ROLL_P", encode(4.0, REAL32), REAL32), 0.5)
    assert pv.name == "MC_ROLL_P" and decode(pv.raw, REAL32) == 4.0 and s.get("MC_ROLL_P") == 4.0
    assert seen == [("MC_ROLL_P", 6.5, 4.0)]


def test_int32_is_bytewise_even_when_the_float_is_nan():
    s = server()
    raw = encode(-7, INT32)
    assert math.isnan(struct.unpack("<f", raw)[0])  # the bit pattern a float trip would mangle
    (pv,) = s.handle(SetRequest(1, 1, "SYS_AUTOSTART", raw, INT32), 0)
    assert pv.raw == raw and s.get("SYS_AUTOSTART") == -7


def test_refused_set_is_answered_with_the_current_value():
    s = server(validate=range_validator({"MC_ROLL_P": (0.0, 12.0)}))
    (pv,) = s.handle(SetRequest(1, 1, "MC_ROLL_P", encode(99.0, REAL32), REAL32), 2.0)
    assert decode(pv.raw, REAL32) == 6.5 and s.get("MC_ROLL_P") == 6.5
    assert s.refusals[-1].name == "MC_ROLL_P" and "maximum" in s.refusals[-1].reason
    (pv,) = s.handle(SetRequest(1, 1, "MC_ROLL_P", encode(float("nan"), REAL32), REAL32), 2.0)
    assert s.get("MC_ROLL_P") == 6.5 and "finite" in s.refusals[-1].reason
    (pv,) = s.handle(SetRequest(1, 1, "MC_ROLL_P", encode(3, INT32), INT32), 2.0)  # wrong type
    assert pv.param_type == REAL32 and s.get("MC_ROLL_P") == 6.5 and len(s.refusals) == 3
    assert s.handle(SetRequest(1, 1, "NO_SUCH", encode(1.0, REAL32), REAL32), 2.0) == []


def test_a_new_list_request_restarts_the_stream():
    s = server(rate_hz=1000.0)
    s.handle(ListRequest(1, 1), 0.0)
    s.due(0.001)
    s.handle(ListRequest(1, 1), 0.5)
    assert [m.name for m in s.due(0.5)] == [HASH_CHECK]


def test_bad_names_and_rates_are_config_errors():
    from quadtune.core.errors import ConfigError

    with pytest.raises(ConfigError):
        ParamServer({"A_NAME_THAT_IS_TOO_LONG": (REAL32, 1.0)})
    with pytest.raises(ConfigError):
        ParamServer(TABLE, rate_hz=0)
