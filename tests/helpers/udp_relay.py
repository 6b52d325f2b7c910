"""A fault-injecting UDP relay between a MAVLink client (udpout) and a server (udpin).

The client sends to ``127.0.0.1:relay.port``; the relay forwards to the server and sends the
server's datagrams back to the last client address. Faults, per direction, all from one seeded
``random.Random``:

- ``drop``: probability of losing a datagram;
- ``duplicate``: probability of sending it twice;
- ``reorder``: probability of holding it back ``reorder_s`` so that later ones overtake it;
- ``delay_s``: a fixed latency added to every datagram;
- a cut: once the ``cut_at``-th client→server datagram of type ``cut_msgid`` (any type if None)
  has been forwarded, everything in both directions is dropped for ``cut_for_s`` seconds
  (None: until :meth:`heal`);
- ``armed``: rewrite every HEARTBEAT from the server to have the SAFETY_ARMED flag set (an
  attribute: a test may set it while a command runs); ``arm_after``: set ``armed`` once that
  many client→server PARAM_SETs have been forwarded (the vehicle arms during a write);
- ``pace_per_s``: forward server→client PARAM_VALUEs at most at this rate, queued in order
  (PX4 SITL streams its parameters at about 1,000 per second).

Use it as a context manager in tests (a thread), or run it:
``python tests/helpers/udp_relay.py LISTEN_PORT SERVER_PORT --drop 0.2 --seed 1``.
"""

from __future__ import annotations

import argparse
import heapq
import random
import select
import socket
import struct
import threading
import time
from dataclasses import dataclass, field

HEARTBEAT_ID, HEARTBEAT_CRC_EXTRA = 0, 50
PARAM_SET_ID = 23
PARAM_VALUE_ID = 22


@dataclass
class Faults:
    """Fault rates for one direction; probabilities in 0..1, times in seconds."""

    drop: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    reorder_s: float = 0.02
    delay_s: float = 0.0


@dataclass
class Stats:
    """Datagram counts per direction ("up": client→server, "down": server→client)."""

    seen: dict[str, int] = field(default_factory=lambda: {"up": 0, "down": 0})
    dropped: dict[str, int] = field(default_factory=lambda: {"up": 0, "down": 0})
    duplicated: dict[str, int] = field(default_factory=lambda: {"up": 0, "down": 0})
    reordered: dict[str, int] = field(default_factory=lambda: {"up": 0, "down": 0})
    cut_dropped: int = 0
    up_msgids: list[int] = field(default_factory=list)  # every client→server message forwarded


def msgid(data: bytes) -> int | None:
    """The MAVLink message id of the first frame in a datagram (v1 or v2), or None."""
    if len(data) >= 10 and data[0] == 0xFD:
        return data[7] | data[8] << 8 | data[9] << 16
    if len(data) >= 6 and data[0] == 0xFE:
        return data[5]
    return None


def _x25(buf: bytes) -> int:
    crc = 0xFFFF
    for b in buf:
        tmp = b ^ (crc & 0xFF)
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


def set_armed(data: bytes) -> bytes:
    """A MAVLink 2 HEARTBEAT with base_mode's SAFETY_ARMED bit set and the CRC recomputed."""
    if msgid(data) != HEARTBEAT_ID or data[0] != 0xFD or data[2] & 1:  # v2, unsigned only
        return data
    plen = data[1]
    payload = bytearray(data[10 : 10 + plen].ljust(9, b"\0"))
    payload[6] |= 0x80  # MAV_MODE_FLAG_SAFETY_ARMED
    while len(payload) > 1 and payload[-1] == 0:
        payload.pop()
    head = bytearray(data[:10])
    head[1] = len(payload)
    body = bytes(head) + bytes(payload)
    crc = _x25(body[1:] + bytes([HEARTBEAT_CRC_EXTRA]))
    return body + struct.pack("<H", crc)


class UdpRelay:
    """A relay thread on ``127.0.0.1:port`` forwarding to ``127.0.0.1:server_port``."""

    def __init__(
        self,
        server_port: int,
        *,
        up: Faults | None = None,
        down: Faults | None = None,
        seed: int = 0,
        cut_at: int | None = None,
        cut_msgid: int | None = None,
        cut_for_s: float | None = None,
        armed: bool = False,
        arm_after: int | None = None,
        pace_per_s: float | None = None,
        listen_port: int = 0,
    ) -> None:
        self.server = ("127.0.0.1", server_port)
        self.faults = {"up": up or Faults(), "down": down or Faults()}
        self.rng = random.Random(seed)
        self.cut_at, self.cut_msgid, self.cut_for_s = cut_at, cut_msgid, cut_for_s
        self.armed = armed
        self.arm_after = arm_after
        self.pace_s = 1.0 / pace_per_s if pace_per_s else 0.0
        self._paced_until = 0.0
        self._sets = 0
        self.stats = Stats()
        self._cut_until: float | None = None
        self._cut_count = 0
        self._client: tuple[str, int] | None = None
        self._front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._front.bind(("127.0.0.1", listen_port))
        self._back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._back.bind(("127.0.0.1", 0))
        self.port = self._front.getsockname()[1]
        self._queue: list[tuple[float, int, str, bytes]] = []
        self._seq = 0
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="udp-relay", daemon=True)

    @property
    def url(self) -> str:
        """What the client connects to."""
        return f"udpout:127.0.0.1:{self.port}"

    @property
    def cut_active(self) -> bool:
        return self._cut_until is not None and time.monotonic() < self._cut_until

    def heal(self) -> None:
        """End a cut now."""
        with self._lock:
            self._cut_until = None

    def start(self) -> UdpRelay:
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._front.close()
        self._back.close()

    def __enter__(self) -> UdpRelay:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _push(self, when: float, direction: str, data: bytes) -> None:
        self._seq += 1
        heapq.heappush(self._queue, (when, self._seq, direction, data))

    def _accept(self, direction: str, data: bytes) -> None:
        """Apply cut and faults to one datagram; schedule what survives."""
        now = time.monotonic()
        with self._lock:
            self.stats.seen[direction] += 1
            if self._cut_until is not None and now < self._cut_until:
                self.stats.cut_dropped += 1
                return
            f = self.faults[direction]
            if self.rng.random() < f.drop:
                self.stats.dropped[direction] += 1
                return
            if direction == "down" and self.armed:
                data = set_armed(data)
            when = now + f.delay_s
            if direction == "down" and self.pace_s and msgid(data) == PARAM_VALUE_ID:
                when = self._paced_until = max(when, self._paced_until + self.pace_s)
            if self.rng.random() < f.reorder:
                self.stats.reordered[direction] += 1
                when += f.reorder_s
            self._push(when, direction, data)
            if self.rng.random() < f.duplicate:
                self.stats.duplicated[direction] += 1
                self._push(when + 0.001, direction, data)
            if direction == "up":
                mid = msgid(data)
                self.stats.up_msgids.append(-1 if mid is None else mid)
                self._sets += mid == PARAM_SET_ID
                if self.arm_after is not None and self._sets >= self.arm_after:
                    self.armed = True
                if self.cut_at is not None and (self.cut_msgid is None or mid == self.cut_msgid):
                    self._cut_count += 1
                    if self._cut_count == self.cut_at:
                        span = self.cut_for_s if self.cut_for_s is not None else float("inf")
                        self._cut_until = now + span

    def _run(self) -> None:
        socks = [self._front, self._back]
        while not self._stop.is_set():
            now = time.monotonic()
            while self._queue and self._queue[0][0] <= now:
                _, _, direction, data = heapq.heappop(self._queue)
                try:
                    if direction == "up":
                        self._back.sendto(data, self.server)
                    elif self._client is not None:
                        self._front.sendto(data, self._client)
                except OSError:
                    pass  # the peer is gone; the test will notice
            wait = 0.05 if not self._queue else max(0.0, self._queue[0][0] - time.monotonic())
            readable, _, _ = select.select(socks, [], [], min(wait, 0.05))
            for sock in readable:
                try:
                    data, addr = sock.recvfrom(65535)
                except OSError:
                    continue
                if sock is self._front:
                    self._client = addr
                    self._accept("up", data)
                else:
                    self._accept("down", data)


def main() -> None:
    ap = argparse.ArgumentParser(description="fault-injecting UDP relay for MAVLink")
    ap.add_argument("listen_port", type=int, help="0 picks a free port")
    ap.add_argument("server_port", type=int)
    ap.add_argument("--drop", type=float, default=0.0)
    ap.add_argument("--duplicate", type=float, default=0.0)
    ap.add_argument("--reorder", type=float, default=0.0)
    ap.add_argument("--delay", type=float, default=0.0)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    f = Faults(a.drop, a.duplicate, a.reorder, 0.02, a.delay)
    down = Faults(**vars(f))
    with UdpRelay(a.server_port, up=f, down=down, seed=a.seed, listen_port=a.listen_port) as relay:
        print(f"relay {relay.url} -> 127.0.0.1:{a.server_port}", flush=True)
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass


if __name__ == "__main__":
    main()
