"""The sitl's MAVLink records: decoding setpoints and commands, encoding telemetry (no sockets)."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common

from quadtune.mavlink import sitl_link as sl
from quadtune.px4 import modes as px4_modes


class _Sink:
    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, buf: bytes) -> None:
        self.frames.append(bytes(buf))


def _roundtrip(msg):
    """``msg`` packed by a client (system 255) and parsed back, as the sitl receives it."""
    sink = _Sink()
    mav = common.MAVLink(sink, srcSystem=255, srcComponent=190)
    mav.send(msg)
    return common.MAVLink(None).parse_buffer(sink.frames[0])[0]


def test_attitude_target_masks():
    q = [0.9, 0.1, 0.2, 0.3]
    msg = common.MAVLink_set_attitude_target_message(0, 1, 1, 7, q, 1, 2, 3, 0.45)
    rec = sl.decode(_roundtrip(msg))
    assert rec.q is not None and max(abs(a - b) for a, b in zip(rec.q, q, strict=True)) < 1e-6
    assert rec.body_rates_rad_s == (None, None, None) and abs(rec.thrust - 0.45) < 1e-6
    msg = common.MAVLink_set_attitude_target_message(0, 1, 1, 128 | 64, q, 1, 2, 3, 0.5)
    rates = sl.decode(_roundtrip(msg))
    assert rates.q is None and rates.thrust is None and rates.body_rates_rad_s == (1.0, 2.0, 3.0)


def test_position_target_mask_means_not_given():
    msg = common.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, 1, 8 | 16 | 32 | 64 | 128 | 256 | 2048, 1, 2, -3, 4, 5, 6, 7, 8, 9, 0.5, 0.1
    )  # position and yaw only
    rec = sl.decode(_roundtrip(msg))
    assert rec.pos_ned_m == (1.0, 2.0, -3.0) and rec.yaw_rad == 0.5
    assert all(math.isnan(v) for v in rec.vel_ned_m_s + rec.acc_ned_m_s2)
    assert math.isnan(rec.yaw_rate_rad_s)


def test_set_mode_is_a_do_set_mode_without_ack():
    cm = px4_modes.custom_mode(px4_modes.MAIN_AUTO, px4_modes.SUB_LOITER)
    rec = sl.decode(_roundtrip(common.MAVLink_set_mode_message(1, 1, cm)))
    assert rec.command == sl.CMD_DO_SET_MODE and not rec.ack
    assert px4_modes.nav_state_of(int(rec.params[1]), int(rec.params[2])) == 4


def test_px4_custom_modes_both_ways():
    for nav, (main, sub) in px4_modes.MODE_BY_NAV_STATE.items():
        mode = px4_modes.custom_mode_of(nav)
        assert px4_modes.split_custom_mode(mode) == (main, sub)
        assert px4_modes.nav_state_of(main, sub) == nav
    assert px4_modes.custom_mode(6) == 6 << 16  # OFFBOARD as PX4 reports it


def test_telemetry_encodes_px4_heartbeat_and_body_frame_odometry():
    sink = _Sink()
    mav = common.MAVLink(sink, srcSystem=1, srcComponent=1)
    yaw90 = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))
    tel = sl.Telemetry(1.5, (1.0, 2.0, -3.0), (1.0, 0.0, 0.0), yaw90, (0.0, 0.0, 0.1), True,
                       px4_modes.custom_mode(6), 6, 2)  # fmt: skip
    for msgid in (sl.MSG_HEARTBEAT, sl.MSG_ODOMETRY, sl.MSG_LOCAL_POSITION_NED):
        assert sl._send_stream(mav, msgid, tel)
    parser = common.MAVLink(None)
    hb, odo, lp = (parser.parse_buffer(f)[0] for f in sink.frames)
    assert (hb.type, hb.autopilot, hb.custom_mode) == (2, 12, 6 << 16)
    assert hb.base_mode & 128 and hb.base_mode & 1
    assert (odo.frame_id, odo.child_frame_id) == (1, 12)
    # heading east: north velocity is to the body's left, -y in FRD
    assert abs(odo.vx) < 1e-6 and abs(odo.vy + 1.0) < 1e-6
    assert lp.time_boot_ms == 1500 and (lp.x, lp.z) == (1.0, -3.0)
