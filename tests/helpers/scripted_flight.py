"""One scripted flight, flown the same way on a real PX4 SITL and on ``quadtune sitl``.

A plain pymavlink client on the off-board link (no quadtune code in the loop): stream
position setpoints at the start point, OFFBOARD, arm, climb to ``height_m`` with position
setpoints, hold, stop the setpoints for ``loss_s`` (PX4's off-board-loss failsafe) and resume
them (PX4 re-enters OFFBOARD), ask for HOLD (AUTO_LOITER), then AUTO_LAND until disarmed, and
watch a few seconds more. Beside it, a listener on the truth port reads the simulator's ground truth
(HIL_STATE_QUATERNION, as SIH sends it to 19410+i).

:func:`fly_script` returns a :class:`FlightTrace`: the modes seen in HEARTBEAT (deduplicated),
every COMMAND_ACK of the HOLD request, and each LOCAL_POSITION_NED paired with the nearest
truth sample, from which :func:`error_stats` gives estimate-minus-truth statistics.
"""

from __future__ import annotations

import os
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quadtune.core.frames import ne_offset_m

SETPOINT_HZ = 20.0
POS_ONLY_MASK = 0b0000_1101_1111_1000  # position + yaw; velocity, acceleration, yaw rate ignored
HOLD = (4, 3)
LAND = (4, 6)
OFFBOARD = (6, 0)


@dataclass
class FlightTrace:
    """What one scripted flight saw (times are wall seconds since the script started)."""

    modes: list[tuple[float, int, int, bool]] = field(default_factory=list)  # t, main, sub, armed
    hold_acks: list[int] = field(default_factory=list)
    acks: list[tuple[int, int]] = field(default_factory=list)  # every (command, result)
    pairs: list[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=list)
    vel_pairs: list[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=list)
    accuracy: list[tuple[float, float, float]] = field(default_factory=list)  # t, horiz, vert
    notes: list[str] = field(default_factory=list)

    def mode_sequence(self) -> list[tuple[int, int, bool]]:
        """The (main, sub, armed) changes, consecutive duplicates removed."""
        out: list[tuple[int, int, bool]] = []
        for _t, main, sub, armed in self.modes:
            if not out or out[-1] != (main, sub, armed):
                out.append((main, sub, armed))
        return out


class TruthListener:
    """HIL_STATE_QUATERNION on a UDP port, in a thread: the newest truth NED position."""

    def __init__(self, port: int) -> None:
        from pymavlink.dialects.v20 import common

        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(0.1)
        self.mav = common.MAVLink(None)
        self.mav.robust_parsing = True
        self.ref: tuple[float, float, float] | None = None
        self.samples: list[tuple[float, np.ndarray]] = []  # (wall time, NED m from the ref)
        self.velocities: list[tuple[float, np.ndarray]] = []  # (wall time, NED m/s)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.sock.recv(65535)
            except (TimeoutError, OSError):
                continue
            for m in self.mav.parse_buffer(data) or []:
                if m.get_type() == "HIL_STATE_QUATERNION":
                    self._add(m)

    def _add(self, m: Any) -> None:
        lat, lon, alt = m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3
        if self.ref is None:
            self.ref = (lat, lon, alt)
        lat0, lon0, alt0 = self.ref
        n, e = ne_offset_m(lat0, lon0, lat, lon)
        now = time.monotonic()
        self.samples.append((now, np.array([n, e, -(alt - alt0)])))
        self.velocities.append((now, np.array([m.vx, m.vy, m.vz]) / 100.0))

    def nearest(
        self, t: float, max_gap_s: float = 0.05, velocity: bool = False
    ) -> np.ndarray | None:
        best = None
        for ts, pos in reversed((self.velocities if velocity else self.samples)[-10:]):
            if abs(ts - t) <= max_gap_s and (best is None or abs(ts - t) < abs(best[0] - t)):
                best = (ts, pos)
        return None if best is None else best[1]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self.sock.close()


class _Pilot:
    """The off-board client: reads the link, records, streams setpoints when asked."""

    def __init__(self, url: str, truth: TruthListener, trace: FlightTrace) -> None:
        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink import mavutil

        self.conn = mavutil.mavlink_connection(url, source_system=255, source_component=190)
        self.truth, self.trace = truth, trace
        self.t0 = time.monotonic()
        self.sysid = 1
        self.pos = np.zeros(3)
        self.acks: list[tuple[int, int]] = []
        self.armed = False
        self.landed_state = 0
        self.sp: np.ndarray | None = None
        self._next_sp = 0.0

    def now(self) -> float:
        return time.monotonic() - self.t0

    def pump(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while True:
            self._stream()
            left = end - time.monotonic()
            if left <= 0:
                return
            m = self.conn.recv_match(blocking=True, timeout=min(left, 0.01))
            while m is not None:
                self._on(m)
                m = self.conn.recv_match(blocking=False)

    def _on(self, m: Any) -> None:
        kind, t = m.get_type(), time.monotonic()
        if kind == "HEARTBEAT" and m.get_srcComponent() == 1:
            self.sysid = m.get_srcSystem()
            self.armed = bool(m.base_mode & 128)
            cm = m.custom_mode
            self.trace.modes.append((self.now(), (cm >> 16) & 0xFF, (cm >> 24) & 0xFF, self.armed))
        elif kind == "LOCAL_POSITION_NED":
            self.pos = np.array([m.x, m.y, m.z])
            truth = self.truth.nearest(t)
            if truth is not None:
                self.trace.pairs.append((self.now(), self.pos.copy(), truth))
            truth_v = self.truth.nearest(t, velocity=True)
            if truth_v is not None:
                self.trace.vel_pairs.append((self.now(), np.array([m.vx, m.vy, m.vz]), truth_v))
        elif kind == "ESTIMATOR_STATUS":
            self.trace.accuracy.append((self.now(), float(m.pos_horiz_accuracy),
                                        float(m.pos_vert_accuracy)))  # fmt: skip
        elif kind == "EXTENDED_SYS_STATE":
            self.landed_state = int(m.landed_state)
        elif kind == "COMMAND_ACK":
            self.acks.append((int(m.command), int(m.result)))
            self.trace.acks.append((int(m.command), int(m.result)))
        elif kind == "STATUSTEXT":
            self.trace.notes.append(f"{self.now():.2f} s: {m.text}")

    def _stream(self) -> None:
        if self.sp is None or time.monotonic() < self._next_sp:
            return
        self._next_sp = time.monotonic() + 1.0 / SETPOINT_HZ
        x, y, z = (float(v) for v in self.sp)
        self.conn.mav.set_position_target_local_ned_send(
            int(self.now() * 1000), self.sysid, 1, 1, POS_ONLY_MASK,
            x, y, z, 0, 0, 0, 0, 0, 0, 0.0, 0.0,
        )  # fmt: skip

    def command(self, command: int, *params: float) -> None:
        p = [*params, *([0.0] * (7 - len(params)))]
        self.conn.mav.command_long_send(self.sysid, 1, command, 0, *p)

    def set_mode(self, main: int, sub: int) -> None:
        self.command(176, 1, main, sub)

    def wait_for(self, pred: Any, timeout_s: float, what: str) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            self.pump(0.05)
            if pred():
                return
        raise AssertionError(f"scripted flight: timed out after {timeout_s:g} s: {what}")

    def close(self) -> None:
        self.conn.close()


class ScriptedFlight:
    """The flight's two sockets, bound at once (port 0: one the OS picks), then :meth:`fly`.

    Binding before the peer starts means a stand-in can be told the ports without a race.
    """

    def __init__(self, offboard_port: int = 0, truth_port: int = 0) -> None:
        self.trace = FlightTrace()
        self.truth = TruthListener(truth_port)
        self.pilot = _Pilot(f"udpin:127.0.0.1:{offboard_port}", self.truth, self.trace)

    @property
    def offboard_port(self) -> int:
        return int(self.pilot.conn.port.getsockname()[1])

    @property
    def truth_port(self) -> int:
        return int(self.truth.sock.getsockname()[1])

    def fly(self, height_m: float = 1.0, hold_s: float = 6.0, loss_s: float = 2.5,
            watch_s: float = 3.0) -> FlightTrace:  # fmt: skip
        """Fly it (see the module docstring); the trace. Closes the sockets."""
        pilot, trace, truth = self.pilot, self.trace, self.truth
        try:
            pilot.wait_for(lambda: trace.modes and truth.samples and trace.pairs, 60.0,
                           "heartbeat, position and truth")  # fmt: skip
            pilot.pump(3.0)  # settle the estimate on the ground (and record it)
            start = pilot.pos.copy()
            pilot.sp = start.copy()
            pilot.pump(1.5)  # pre-stream before OFFBOARD
            pilot.set_mode(*OFFBOARD)
            pilot.wait_for(lambda: trace.modes[-1][1:3] == OFFBOARD, 5.0, "OFFBOARD")
            pilot.command(400, 1.0)
            pilot.wait_for(lambda: pilot.armed, 5.0, "armed")
            pilot.sp = np.array([start[0], start[1], -height_m])
            pilot.pump(hold_s + 3.0)  # climb and hold
            if loss_s > 0:
                sp, pilot.sp = pilot.sp, None
                pilot.pump(loss_s)  # longer than COM_OF_LOSS_T: the failsafe
                pilot.sp = sp
                pilot.pump(3.0)  # setpoints again
            n_acks = len(pilot.acks)
            pilot.set_mode(*HOLD)
            pilot.pump(1.5)
            trace.hold_acks = [r for c, r in pilot.acks[n_acks:] if c == 176]
            pilot.set_mode(*LAND)
            pilot.wait_for(lambda: trace.modes[-1][1:3] == LAND, 5.0, "AUTO_LAND")
            pilot.sp = None  # AUTO_LAND flies itself
            pilot.wait_for(lambda: not pilot.armed, 40.0, "landed and disarmed")
            pilot.pump(watch_s)
        finally:
            self.close()
        return trace

    def close(self) -> None:
        self.pilot.close()
        self.truth.close()


def fly_script(offboard_url: str, truth_port: int, **kw: float) -> FlightTrace:
    """The scripted flight against a peer sending to ``offboard_url`` (udpin:HOST:PORT)."""
    return ScriptedFlight(int(offboard_url.rsplit(":", 1)[1]), truth_port).fly(**kw)


def armed_window(trace: FlightTrace) -> tuple[float, float]:
    """(first, last) time the heartbeat said armed."""
    armed = [t for t, _m, _s, a in trace.modes if a]
    return armed[0], armed[-1]


def error_stats(trace: FlightTrace) -> dict[str, float]:
    """Estimate minus truth while armed, after aligning the frames on the ground.

    The truth's origin is its first sample and the estimate's frame is the autopilot's own, so
    the mean error on the ground before arming (the frames' offset) is removed first. Then:
    per-axis mean and spread, the horizontal and vertical RMS of the error (``*_total_rms_m``)
    and of its deviation from its own mean (``horiz_rms_m``, ``vert_rms_m``: the wander).
    """
    t_arm, t_disarm = armed_window(trace)
    ground = np.array([e - g for t, e, g in trace.pairs if t < t_arm])
    offset = ground.mean(axis=0) if len(ground) else np.zeros(3)
    err = np.array([e - g - offset for t, e, g in trace.pairs if t_arm <= t <= t_disarm])
    mean = err.mean(axis=0)
    dev = err - mean
    return {
        "n": float(len(err)),
        "mean_n_m": float(mean[0]),
        "mean_e_m": float(mean[1]),
        "mean_d_m": float(mean[2]),
        "std_n_m": float(dev[:, 0].std()),
        "std_e_m": float(dev[:, 1].std()),
        "std_d_m": float(dev[:, 2].std()),
        "horiz_rms_m": float(np.sqrt(np.mean(dev[:, 0] ** 2 + dev[:, 1] ** 2))),
        "vert_rms_m": float(np.sqrt(np.mean(dev[:, 2] ** 2))),
        "horiz_total_rms_m": float(np.sqrt(np.mean(err[:, 0] ** 2 + err[:, 1] ** 2))),
        "vert_total_rms_m": float(np.sqrt(np.mean(err[:, 2] ** 2))),
        **velocity_stats(trace, t_arm, t_disarm),
    }


def velocity_stats(trace: FlightTrace, t0: float, t1: float) -> dict[str, float]:
    """RMS of the velocity estimate minus the truth in [t0, t1] (truth in cm/s, as sent)."""
    err = np.array([e - g for t, e, g in trace.vel_pairs if t0 <= t <= t1])
    if not len(err):
        return {}
    return {
        "vel_horiz_rms_m_s": float(np.sqrt(np.mean(err[:, 0] ** 2 + err[:, 1] ** 2))),
        "vel_vert_rms_m_s": float(np.sqrt(np.mean(err[:, 2] ** 2))),
    }
