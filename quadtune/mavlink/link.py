"""Swappable MAVLink links: the few messages the parameter protocol needs, and two transports.

:class:`Link` is the interface, in the spirit of httpx's ``MockTransport``. :class:`MavutilLink`
speaks real MAVLink 2 through pymavlink; ``FakeLink`` (tests/helpers/fake_link.py) talks to an
in-memory vehicle for fast unit tests.

Parameter values travel as their raw 4 wire bytes (``raw``), never as a Python float: INT32
values are encoded bytewise, and some of those bit patterns are signalling NaNs that a
float32 → float64 → float32 trip would silently change.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import socket
import struct
from dataclasses import dataclass
from typing import Any, Protocol

from quadtune.core.errors import ConfigError, LinkError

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


NET_SCHEMES = ("udpin", "udpout", "udp", "udpbcast", "tcp", "tcpin")
URL_FORMS = (
    "udpin:HOST:PORT (udpin:0.0.0.0:14550 for PX4's ground-station stream), udpout:HOST:PORT, "
    "tcp:HOST:PORT, or a serial device such as /dev/ttyUSB0,57600"
)


@dataclass(frozen=True)
class Endpoint:
    """A ``--connect`` URL taken apart: ``scheme`` is a network scheme or ``serial``."""

    scheme: str
    host: str
    port: int
    baud: int = 57600

    def resolve(self, url: str) -> None:
        """Raise LinkError naming the host when it has no IPv4 address."""
        if self.scheme == "serial":
            return
        try:
            socket.getaddrinfo(self.host, self.port, socket.AF_INET)
        except (OSError, UnicodeError) as exc:
            why = getattr(exc, "strerror", None) or str(exc)
            raise LinkError(f"{url}: cannot resolve host {self.host!r} ({why})") from None


def parse_url(url: str) -> Endpoint:
    """Check the form of a ``--connect`` URL; ConfigError (with the forms that work) if not."""
    bad = f"--connect {url!r}: expected {URL_FORMS}"
    if not url or len(url) > 512 or not url.isprintable():
        raise ConfigError(bad)
    scheme, sep, rest = url.partition(":")
    if sep and scheme.lower() in NET_SCHEMES:
        host, sep2, port_s = rest.rpartition(":")
        if not sep2 or not host or not port_s.isdigit() or not 1 <= int(port_s) <= 65535:
            raise ConfigError(
                f"--connect {url!r}: expected {scheme}:HOST:PORT with a port in 1..65535"
            )
        return Endpoint(scheme.lower(), host, int(port_s))
    if url.startswith("/") or re.fullmatch(r"(?i)com\d+(,.*)?", url):
        device, comma, baud_s = url.partition(",")
        if comma and (not baud_s.isdigit() or not 0 < int(baud_s) <= 10_000_000):
            raise ConfigError(
                f"--connect {url!r}: expected a baud rate after ',', found {baud_s!r}"
            )
        return Endpoint("serial", device, 0, int(baud_s) if comma else 57600)
    raise ConfigError(bad)


class MavutilLink:
    """A pymavlink connection to ``url``: ``udpin:``, ``udpout:``, ``tcp:``, ``/dev/ttyX,57600``."""

    def __init__(self, url: str) -> None:
        os.environ.setdefault("MAVLINK20", "1")  # common dialect, MAVLink 2 framing
        from pymavlink import mavutil

        self.url = url
        ep = parse_url(url)
        ep.resolve(url)
        device = url.partition(",")[0] if ep.scheme == "serial" else url
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # pymavlink prints its retries
                self._conn = mavutil.mavlink_connection(
                    device,
                    baud=ep.baud,
                    source_system=GCS_SYSTEM,
                    source_component=GCS_COMPONENT,
                    autoreconnect=False,
                )
        except ModuleNotFoundError as exc:
            raise LinkError(
                f"{url}: a serial device needs the {exc.name} module (pip install pyserial)"
            ) from None
        except Exception as exc:  # pymavlink raises bare OSError/serial errors/ValueError
            why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
            raise LinkError(f"{url}: cannot open the connection ({why})") from None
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
        """The next HEARTBEAT or PARAM_VALUE, waiting up to ``timeout_s`` (wall time).

        ``recv(0.0)`` returns what is already queued without waiting, or None. pymavlink's
        ``recv_match(timeout=0)`` gives up before it reads anything, so that case goes through
        its non-blocking form instead (``timeout=None``).
        """
        left = max(0.0, timeout_s)
        kinds = ["HEARTBEAT", "PARAM_VALUE"]
        if left > 0:
            msg = self._conn.recv_match(type=kinds, blocking=True, timeout=left)
        else:
            msg = self._conn.recv_match(type=kinds, blocking=False, timeout=None)
        if msg is None:
            return None
        return _message(msg)

    def close(self) -> None:
        self._conn.close()


def _message(msg: Any) -> Message:
    """Our message type for a pymavlink HEARTBEAT or PARAM_VALUE."""
    if msg.get_type() == "HEARTBEAT":
        return Heartbeat(
            msg.get_srcSystem(), msg.get_srcComponent(), msg.type, msg.autopilot, msg.base_mode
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


def _raw_param_value(frame: bytes) -> bytes:
    """The 4 param_value bytes of a PARAM_VALUE frame (the first payload field).

    pymavlink 2.4.50's ``get_payload()`` assumes a 6-byte header, so for MAVLink 2 (10 bytes)
    it is off by four; read the frame instead. MAVLink 2 strips trailing zero bytes.
    """
    start = 10 if frame[:1] == b"\xfd" else 6
    plen = frame[1]
    return (frame[start : start + min(plen, 4)] + b"\0\0\0\0")[:4]
