"""Swappable MAVLink links: the few messages the parameter protocol needs, and two transports.

:class:`Link` is the interface, in the spirit of httpx's ``MockTransport``. :class:`MavutilLink`
speaks real MAVLink 2 through pymavlink; :class:`quadtune.mavlink.fake.FakeLink` talks to an
in-memory vehicle for fast unit tests.

Parameter values travel as their raw 4 wire bytes (``raw``), never as a Python float: INT32
values are encoded bytewise, and some of those bit patterns are signalling NaNs that a
float32 → float64 → float32 trip would silently change.
"""

from __future__ import annotations

import contextlib
import io
import os
import struct
import time
from dataclasses import dataclass
from typing import Protocol

from quadtune.core.errors import LinkError

MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
MAV_MODE_FLAG_SAFETY_ARMED = 128
GCS_SYSTEM = 255  # our own identity, that of a ground station
GCS_COMPONENT = 190  # MAV_COMP_ID_MISSIONPLANNER


@dataclass(frozen=True)
class Heartbeat:
    """A HEARTBEAT from ``system``/``component``; ``armed`` is base_mode's safety-armed flag."""

    system: int
    component: int
    mav_type: int
    autopilot: int
    base_mode: int

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def is_vehicle(self) -> bool:
        """True unless it comes from a ground station or a non-autopilot component."""
        return self.mav_type != MAV_TYPE_GCS and self.autopilot != MAV_AUTOPILOT_INVALID


@dataclass(frozen=True)
class ParamValue:
    """A PARAM_VALUE: ``raw`` is the 4-byte little-endian param_value field as sent."""

    name: str
    raw: bytes
    param_type: int
    count: int
    index: int
    system: int
    component: int


Message = Heartbeat | ParamValue


class Link(Protocol):
    """What the parameter protocol needs from a transport. ``recv`` returns None on timeout."""

    def send_heartbeat(self) -> None: ...

    def request_list(self, system: int, component: int) -> None: ...

    def request_read(
        self, system: int, component: int, name: str = "", index: int = -1
    ) -> None: ...

    def send_set(
        self, system: int, component: int, name: str, raw: bytes, param_type: int
    ) -> None: ...

    def recv(self, timeout_s: float) -> Message | None: ...

    def close(self) -> None: ...


class MavutilLink:
    """A pymavlink connection to ``url``: ``udpin:``, ``udpout:``, ``tcp:``, ``/dev/ttyX,57600``."""

    def __init__(self, url: str) -> None:
        os.environ.setdefault("MAVLINK20", "1")  # common dialect, MAVLink 2 framing
        from pymavlink import mavutil

        self.url = url
        device, baud = url, 57600
        if "," in url and not url.startswith(("udp", "tcp")):
            device, _, baud_s = url.partition(",")
            try:
                baud = int(baud_s)
            except ValueError:
                raise LinkError(
                    f"{url}: expected a baud rate after ',', found {baud_s!r}"
                ) from None
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # pymavlink prints its retries
                self._conn = mavutil.mavlink_connection(
                    device,
                    baud=baud,
                    source_system=GCS_SYSTEM,
                    source_component=GCS_COMPONENT,
                    autoreconnect=False,
                )
        except ModuleNotFoundError as exc:
            raise LinkError(
                f"{url}: not a udpin:/udpout:/tcp: URL, so a serial device, which needs the "
                f"{exc.name} module (pip install pyserial)"
            ) from None
        except Exception as exc:  # pymavlink raises bare OSError/serial errors/ValueError
            raise LinkError(f"{url}: cannot open the connection ({exc})") from None
        self._mav = self._conn.mav

    def send_heartbeat(self) -> None:
        self._mav.heartbeat_send(MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, 0, 0, 4)

    def request_list(self, system: int, component: int) -> None:
        self._mav.param_request_list_send(system, component)

    def request_read(self, system: int, component: int, name: str = "", index: int = -1) -> None:
        self._mav.param_request_read_send(system, component, name.encode(), index)

    def send_set(self, system: int, component: int, name: str, raw: bytes, param_type: int) -> None:
        from pymavlink.dialects.v20 import common

        msg = common.MAVLink_param_set_message(system, component, name.encode(), 0.0, param_type)
        payload = raw + struct.pack("<BB16sB", system, component, name.encode(), param_type)
        # Pack the raw bytes ourselves: pymavlink's pack() goes through a Python float.
        msg.pack = lambda mav, force_mavlink1=False: msg._pack(
            mav, msg.crc_extra, payload, force_mavlink1=force_mavlink1
        )
        self._mav.send(msg)

    def recv(self, timeout_s: float) -> Message | None:
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            # pymavlink gives up before reading when timeout is 0: poll without blocking then
            msg = self._conn.recv_match(
                type=["HEARTBEAT", "PARAM_VALUE"], blocking=left > 0, timeout=max(left, 0.0)
            )
            if msg is None:
                return None
            if msg.get_type() == "HEARTBEAT":
                return Heartbeat(
                    msg.get_srcSystem(),
                    msg.get_srcComponent(),
                    msg.type,
                    msg.autopilot,
                    msg.base_mode,
                )
            raw = _raw_param_value(bytes(msg.get_msgbuf()))
            return ParamValue(
                msg.param_id,
                raw,
                msg.param_type,
                msg.param_count,
                msg.param_index,
                msg.get_srcSystem(),
                msg.get_srcComponent(),
            )

    def close(self) -> None:
        self._conn.close()


def _raw_param_value(frame: bytes) -> bytes:
    """The 4 param_value bytes of a PARAM_VALUE frame (the first payload field).

    pymavlink 2.4.50's ``get_payload()`` assumes a 6-byte header, so for MAVLink 2 (10 bytes)
    it is off by four; read the frame instead. MAVLink 2 strips trailing zero bytes.
    """
    start = 10 if frame[:1] == b"\xfd" else 6
    plen = frame[1]
    return (frame[start : start + min(plen, 4)] + b"\0\0\0\0")[:4]
