"""Fly the real PX4 SIH quadrotor as a stock user does and keep PX4's own ULogs.

Two flights, each on a fresh PX4 SITL started through ``tests/helpers/px4_sitl.py``:

- ``circle``: arm, take off in OFFBOARD on position setpoints to 0.85 m, transit to the
  circle start, hold, N laps of ``configs/sih_circle.yaml``'s circle (centre (-0.65, 0.6) m
  NED, radius 0.4 m, z -0.85 m, clockwise seen from above) on position + velocity setpoints
  moving at v_ref (optionally N more laps at ``--step-speed``), hold, AUTO_LAND, disarm.
- ``excite``: hover in OFFBOARD, then SET_ATTITUDE_TARGET roll, pitch and yaw sinusoids and
  small steps around hover (thrust on a height hold of this script's own), a fast straight
  leg there and back on position + velocity setpoints (for drag), hold, AUTO_LAND.

Beside each copied log goes a JSON sidecar with the commanded windows in the log's time base
(seconds since the ULog's start_timestamp; PX4's boot clock is both the log's timestamps and
the ``time_boot_ms`` of the MAVLink messages received, which is how they are related).

    python benchmarks/px4_flights.py circle --speed 0.3 --laps 3 --out /work/px4-flights
    python benchmarks/px4_flights.py circle --speed 0.3 --step-speed 0.6 --laps 2
    python benchmarks/px4_flights.py excite --out /work/px4-flights
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pymavlink import mavutil

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from helpers.px4_sitl import HOW_TO_GET, NEEDS_PX4, Px4Sitl, px4_dir, start_px4  # noqa: E402

CENTRE_NED_M = (-0.65, 0.6)
RADIUS_M = 0.4
Z_NED_M = -0.85
SETPOINT_HZ = 50.0
#: What the logger records (PX4's ``etc/logging/logger_topics.txt`` on the SD card, which
#: replaces the SDLOG_PROFILE selection): topic, interval in ms (0: every update). The rate
#: loop (250 Hz) in full, the rest at 50-100 Hz, which keeps a flight at a few MB.
LOGGER_TOPICS = """\
vehicle_rates_setpoint 0
vehicle_angular_velocity 0
vehicle_attitude_setpoint 0
vehicle_attitude 10
actuator_motors 10
vehicle_thrust_setpoint 20
vehicle_torque_setpoint 20
vehicle_acceleration 20
vehicle_local_position 20
vehicle_local_position_setpoint 20
trajectory_setpoint 20
vehicle_local_position_groundtruth 20
vehicle_attitude_groundtruth 20
vehicle_angular_velocity_groundtruth 20
hover_thrust_estimate 100
vehicle_status 200
vehicle_control_mode 200
vehicle_land_detected 200
failsafe_flags 500
vehicle_command 0
vehicle_command_ack 0
actuator_outputs 100
battery_status 500
cpuload 1000
"""
OFFBOARD = (6, 0)
AUTO_LAND = (4, 6)
POS_ONLY = 0b1101_1111_1000  # x y z and yaw used
POS_VEL = 0b1001_1100_0000  # x y z, vx vy vz and yaw used
ATT_IGNORE_RATES = 0b0000_0111
GRAVITY_M_S2 = 9.80665
HOVER_GUESS = 0.5  # MPC_THR_HOVER, what a stock user knows


@dataclass
class Link:
    """One off-board MAVLink connection with PX4's latest state and its boot clock."""

    px4: Px4Sitl
    conn: Any = None
    boot_ms: int = 0
    boot_host_s: float = 0.0
    pos_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    vel_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    custom_mode: int = 0
    armed: bool = False
    acks: list[tuple[int, int]] = field(default_factory=list)
    texts: list[str] = field(default_factory=list)

    def open(self) -> None:
        self.conn = mavutil.mavlink_connection(
            self.px4.offboard_url, source_system=255, source_component=190
        )
        self.conn.target_system = self.px4.system_id
        self.conn.target_component = 1
        deadline = time.monotonic() + 60
        while not self.boot_ms or self.pos_ned == (0.0, 0.0, 0.0):
            self.poll(0.1)
            if time.monotonic() > deadline:
                raise RuntimeError("no LOCAL_POSITION_NED from PX4")

    def boot_s(self) -> float:
        """PX4's boot clock now, from the last time_boot_ms and the host time since."""
        return self.boot_ms / 1000.0 + (time.monotonic() - self.boot_host_s)

    def poll(self, timeout: float = 0.0) -> None:
        end = time.monotonic() + timeout
        while True:
            msg = self.conn.recv_match(blocking=timeout > 0, timeout=max(end - time.monotonic(), 0))
            if msg is None:
                if time.monotonic() >= end:
                    return
                continue
            self._take(msg)
            if timeout <= 0 and time.monotonic() >= end:
                # drain what is queued without blocking
                continue

    def _take(self, msg: Any) -> None:
        kind = msg.get_type()
        if msg.get_srcSystem() != self.px4.system_id:
            return
        t = getattr(msg, "time_boot_ms", None)
        if t is not None and t >= self.boot_ms:
            self.boot_ms, self.boot_host_s = int(t), time.monotonic()
        if kind == "LOCAL_POSITION_NED":
            self.pos_ned = (msg.x, msg.y, msg.z)
            self.vel_ned = (msg.vx, msg.vy, msg.vz)
        elif kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
            self.custom_mode = msg.custom_mode
            self.armed = bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        elif kind == "COMMAND_ACK":
            self.acks.append((msg.command, msg.result))
        elif kind == "STATUSTEXT":
            self.texts.append(msg.text)

    def command(self, cmd: int, *params: float) -> None:
        p = [*params, 0, 0, 0, 0, 0, 0, 0][:7]
        self.conn.mav.command_long_send(self.px4.system_id, 1, cmd, 0, *p)

    def position(
        self, pos: tuple[float, float, float], vel: tuple[float, float, float] | None = None
    ) -> None:
        mask = POS_ONLY if vel is None else POS_VEL
        v = vel or (0.0, 0.0, 0.0)
        self.conn.mav.set_position_target_local_ned_send(
            int(self.boot_s() * 1000) & 0xFFFFFFFF, self.px4.system_id, 1,
            mavutil.mavlink.MAV_FRAME_LOCAL_NED, mask, *pos, *v, 0, 0, 0, 0.0, 0.0,
        )  # fmt: skip

    def attitude(self, roll: float, pitch: float, yaw: float, thrust: float) -> None:
        q = _quat(roll, pitch, yaw)
        self.conn.mav.set_attitude_target_send(
            int(self.boot_s() * 1000) & 0xFFFFFFFF, self.px4.system_id, 1,
            ATT_IGNORE_RATES, q, 0.0, 0.0, 0.0, thrust,
        )  # fmt: skip

    def mode(self, main: int, sub: int) -> int:
        return (main << 16) | (sub << 24)


def _quat(roll: float, pitch: float, yaw: float) -> list[float]:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]


class Flight:
    """Streams setpoints at 50 Hz and records the commanded windows on PX4's boot clock."""

    def __init__(self, link: Link) -> None:
        self.link = link
        self.windows: list[dict[str, Any]] = []
        self.hold_pos: tuple[float, float, float] = (0.0, 0.0, Z_NED_M)

    def stream(self, seconds: float, send: Callable[[float], None], until: Any = None) -> float:
        """Call ``send(t)`` at 50 Hz for ``seconds`` (or until ``until()``); returns the time."""
        t0 = time.monotonic()
        k = 0
        while True:
            t = time.monotonic() - t0
            if t >= seconds or (until is not None and until()):
                return t
            send(t)
            k += 1
            wait = t0 + k / SETPOINT_HZ - time.monotonic()
            self.link.poll(max(wait, 0.0))

    def window(self, name: str, seconds: float, send: Callable[[float], None], **info: Any) -> None:
        b0 = self.link.boot_s()
        self.stream(seconds, send)
        self.windows.append(
            {"name": name, "boot_t0_s": b0, "boot_t1_s": self.link.boot_s(), **info}
        )

    def hold(self, name: str, pos: tuple[float, float, float], seconds: float) -> None:
        self.hold_pos = pos
        self.window(name, seconds, lambda t: self.link.position(pos), pos_ned_m=list(pos))

    def request_mode(self, main: int, sub: int, keep: Callable[[float], None]) -> None:
        want = self.link.mode(main, sub)
        for _ in range(10):
            self.link.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, main, sub)
            self.stream(1.0, keep, until=lambda: self.link.custom_mode == want)
            if self.link.custom_mode == want:
                return
        raise RuntimeError(f"PX4 did not enter mode {main}/{sub}: {self.link.texts[-5:]}")

    def arm_and_offboard(self) -> None:
        ground = self.link.pos_ned
        keep = lambda t: self.link.position((ground[0], ground[1], ground[2]))  # noqa: E731
        self.stream(1.5, keep)  # setpoints flow >= 1 s before OFFBOARD is asked for
        self.request_mode(*OFFBOARD, keep)
        for _ in range(60):
            self.link.command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            self.stream(1.0, keep, until=lambda: self.link.armed)
            if self.link.armed:
                return
        raise RuntimeError(f"PX4 did not arm: {self.link.texts[-5:]}")

    def takeoff(self) -> None:
        x, y, _ = self.link.pos_ned
        target = (x, y, Z_NED_M)
        self.window("takeoff", 8.0, lambda t: self.link.position(target), pos_ned_m=list(target))
        self.hold_pos = target

    def transit(self, to: tuple[float, float, float], speed: float = 0.5) -> None:
        start = self.hold_pos
        dist = math.dist(start, to)
        dur = max(dist / speed, 0.5)

        def send(t: float) -> None:
            s = min(t / dur, 1.0)
            p = tuple(a + (b - a) * s for a, b in zip(start, to, strict=True))
            v = tuple((b - a) / dur if s < 1 else 0.0 for a, b in zip(start, to, strict=True))
            self.link.position(p, v)  # type: ignore[arg-type]

        self.window("transit", dur + 1.0, send, from_ned_m=list(start), to_ned_m=list(to))
        self.hold_pos = to

    def land(self) -> None:
        keep = lambda t: self.link.position(self.hold_pos)  # noqa: E731
        b0 = self.link.boot_s()
        want = self.link.mode(*AUTO_LAND)
        for _ in range(10):
            self.link.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, *AUTO_LAND)
            self.stream(1.0, keep, until=lambda: self.link.custom_mode == want)
            if self.link.custom_mode == want:
                break
        deadline = time.monotonic() + 60
        while self.link.armed and time.monotonic() < deadline:
            self.link.poll(0.2)
        self.windows.append({"name": "land", "boot_t0_s": b0, "boot_t1_s": self.link.boot_s()})
        time.sleep(2.0)  # the logger closes the file after disarm


def circle_point(theta: float, omega: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Clockwise seen from above in NED: theta from north towards east."""
    cn, ce = CENTRE_NED_M
    pos = (cn + RADIUS_M * math.cos(theta), ce + RADIUS_M * math.sin(theta), Z_NED_M)
    vel = (-RADIUS_M * omega * math.sin(theta), RADIUS_M * omega * math.cos(theta), 0.0)
    return pos, vel


THETA0 = -math.pi / 2  # the circle's point nearest the start (-0.65, 0.0): (-0.65, 0.2)


def fly_laps(f: Flight, speed: float, laps: int, first_lap: int) -> None:
    omega = speed / RADIUS_M
    period = 2 * math.pi / omega
    for k in range(laps):

        def send(t: float) -> None:
            pos, vel = circle_point(THETA0 + omega * t, omega)
            f.link.position(pos, vel)  # type: ignore[arg-type]

        f.window(f"lap{first_lap + k}", period, send, lap=first_lap + k, v_ref_m_s=speed)
    f.hold_pos = circle_point(THETA0, omega)[0]  # type: ignore[assignment]


def circle(f: Flight, args: argparse.Namespace) -> dict[str, Any]:
    f.arm_and_offboard()
    f.takeoff()
    start = circle_point(THETA0, 0.0)[0]
    f.transit(start)  # type: ignore[arg-type]
    f.hold("hold_start", start, 3.0)  # type: ignore[arg-type]
    fly_laps(f, args.speed, args.laps, 1)
    if args.step_speed:
        fly_laps(f, args.step_speed, args.laps, args.laps + 1)
    f.hold("hold_end", f.hold_pos, 3.0)
    f.land()
    return {
        "v_ref_m_s": args.speed,
        "step_v_ref_m_s": args.step_speed,
        "laps": args.laps * (2 if args.step_speed else 1),
        "radius_m": RADIUS_M,
        "centre_ned_m": list(CENTRE_NED_M),
        "z_ned_m": Z_NED_M,
        "direction": "cw",
        "theta0_rad": THETA0,
    }


def _thrust(f: Flight, roll: float, pitch: float) -> float:
    """Hover guess plus a PD height hold, tilted (what a user streaming attitude would do)."""
    z, vz = f.link.pos_ned[2], f.link.vel_ned[2]
    t = HOVER_GUESS + 0.12 * (z - f.hold_pos[2]) + 0.08 * vz
    return min(max(t / (math.cos(roll) * math.cos(pitch)), 0.2), 0.8)


def attitude_window(
    f: Flight, name: str, seconds: float, shape: Callable[[float], tuple[float, float, float]],
    **info: Any,
) -> None:  # fmt: skip
    def send(t: float) -> None:
        r, p, y = shape(t)
        f.link.attitude(r, p, y, _thrust(f, r, p))

    f.window(name, seconds, send, setpoint="attitude", **info)
    f.hold("recover_" + name, f.hold_pos, RECOVER_S)


Rpy = tuple[float, float, float]
RECOVER_S = 2.0  # position hold after each attitude window


def _on_axis(axis: str, value: float) -> Rpy:
    """(roll, pitch, yaw) with ``value`` on ``axis``, 0 on the others."""
    return tuple(value if a == axis else 0.0 for a in ("roll", "pitch", "yaw"))  # type: ignore[return-value]


def excite(f: Flight, args: argparse.Namespace) -> dict[str, Any]:
    f.arm_and_offboard()
    f.takeoff()
    f.hold("hold_hover", f.hold_pos, args.hover_s)
    x, y, z = f.hold_pos
    f.transit((x, y + 1.5, z), speed=0.6)  # ends the hover clearly (speed above 0.3 m/s)
    f.hold("hold_after_transit", f.hold_pos, 2.0)
    amp = math.radians(args.amp_deg)
    sines = []
    for axis in ("roll", "pitch", "yaw"):
        for hz in args.yaw_freqs if axis == "yaw" else args.freqs:
            a = amp * (2 if axis == "yaw" else 1)
            cycles = max(3, round(hz * 3))
            dur = cycles / hz

            def shape(t: float, ax: str = axis, w: float = 2 * math.pi * hz, a: float = a) -> Rpy:
                return _on_axis(ax, a * math.sin(w * t))

            name = f"sine_{axis}_{hz:g}hz"
            attitude_window(f, name, dur, shape, axis=axis, freq_hz=hz, amp_rad=a)
            sines.append(name)
    for axis in ("roll", "pitch", "yaw"):
        a = amp * (2 if axis == "yaw" else 1)

        def step(t: float, ax: str = axis, a: float = a, half: float = args.step_half_s) -> Rpy:
            return _on_axis(ax, a if int(t / half) % 2 == 0 else -a)

        attitude_window(
            f,
            f"steps_{axis}",
            args.steps_s,
            step,
            axis=axis,
            amp_rad=a,
            half_period_s=args.step_half_s,
        )
    # a fast straight leg there and back, for drag
    x, y, z = f.hold_pos
    for sign in (1, -1):
        a_pos = f.hold_pos
        b_pos = (a_pos[0] + sign * args.leg_m, a_pos[1], z)
        leg_transit(f, f"leg_{'north' if sign > 0 else 'south'}", a_pos, b_pos, args.leg_speed)
        f.hold(f"hold_leg_{sign:+d}", b_pos, 2.0)
    f.land()
    return {
        "amp_deg": args.amp_deg,
        "freqs_hz": args.freqs,
        "yaw_freqs_hz": args.yaw_freqs,
        "sines": sines,
        "leg_speed_m_s": args.leg_speed,
        "leg_m": args.leg_m,
    }


def leg_transit(
    f: Flight, name: str, a: tuple[float, ...], b: tuple[float, ...], speed: float
) -> None:
    """Position + velocity setpoints moving at ``speed`` (trapezoid, 1.5 m/s^2 ramps)."""
    acc = 1.5
    dist = math.dist(a, b)
    t_ramp = speed / acc
    t_cruise = (dist - speed * t_ramp) / speed
    dur = 2 * t_ramp + t_cruise
    unit = tuple((q - p) / dist for p, q in zip(a, b, strict=True))

    def s_of(t: float) -> tuple[float, float]:
        if t < t_ramp:
            return 0.5 * acc * t * t, acc * t
        if t < t_ramp + t_cruise:
            return 0.5 * acc * t_ramp**2 + speed * (t - t_ramp), speed
        if t < dur:
            r = dur - t
            return dist - 0.5 * acc * r * r, acc * r
        return dist, 0.0

    def send(t: float) -> None:
        s, v = s_of(t)
        f.link.position(
            tuple(p + u * s for p, u in zip(a, unit, strict=True)),  # type: ignore[arg-type]
            tuple(u * v for u in unit),  # type: ignore[arg-type]
        )

    b0 = f.link.boot_s()
    f.stream(dur, send)
    f.windows.append(
        {
            "name": name,
            "boot_t0_s": b0,
            "boot_t1_s": f.link.boot_s(),
            "cruise_boot_t0_s": b0 + t_ramp,
            "cruise_boot_t1_s": b0 + t_ramp + t_cruise,
            "v_ref_m_s": speed,
            "from_ned_m": list(a),
            "to_ned_m": list(b),
        }
    )
    f.hold_pos = b  # type: ignore[assignment]


def ulog_start_s(path: Path) -> float:
    """The ULog header's start_timestamp (PX4's boot clock, microseconds) in seconds."""
    head = path.read_bytes()[:16]
    if head[:7] != b"ULog\x01\x12\x35":
        raise RuntimeError(f"{path}: not a ULog")
    return struct.unpack("<Q", head[8:16])[0] / 1e6


def sidecar(windows: list[dict[str, Any]], start_s: float) -> list[dict[str, Any]]:
    out = []
    for w in windows:
        row = {k: v for k, v in w.items() if not k.startswith(("boot_", "cruise_boot_"))}
        for key in ("t0_s", "t1_s"):
            row[key] = round(w[f"boot_{key}"] - start_s, 3)
            if f"cruise_boot_{key}" in w:
                row[f"cruise_{key}"] = round(w[f"cruise_boot_{key}"] - start_s, 3)
        row["boot_t0_s"], row["boot_t1_s"] = round(w["boot_t0_s"], 3), round(w["boot_t1_s"], 3)
        out.append(row)
    return out


def _unpack_with_topics(work: Path) -> None:
    """Unpack the PX4 build as run-sih does and add the logger's topic list to its etc/."""
    home = px4_dir()
    if home is None:
        raise SystemExit(f"error: {NEEDS_PX4}: {HOW_TO_GET}")
    subprocess.run(["tar", "-xJf", str(home / "px4-sitl-sih.tar.xz"), "-C", str(work)], check=True)
    (work / "px4" / "bin" / "px4").touch()
    topics = work / "px4" / "etc" / "logging" / "logger_topics.txt"
    topics.parent.mkdir(parents=True, exist_ok=True)
    topics.write_text(LOGGER_TOPICS)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("kind", choices=("circle", "excite"))
    ap.add_argument("--speed", type=float, default=0.3, help="circle v_ref, m/s")
    ap.add_argument("--step-speed", type=float, default=None, help="then as many laps at this")
    ap.add_argument("--laps", type=int, default=3)
    ap.add_argument("--amp-deg", type=float, default=5.0)
    ap.add_argument("--freqs", type=float, nargs="+", default=[0.5, 1.0, 2.0])
    ap.add_argument("--yaw-freqs", type=float, nargs="*", default=[0.5])
    ap.add_argument("--hover-s", type=float, default=8.0, help="excite: hover before, s")
    ap.add_argument("--steps-s", type=float, default=4.0, help="attitude steps per axis, s")
    ap.add_argument("--step-half-s", type=float, default=0.4, help="time between steps, s")
    ap.add_argument("--leg-speed", type=float, default=2.0)
    ap.add_argument("--leg-m", type=float, default=8.0)
    ap.add_argument("--name", default=None, help="file stem (default from kind and speed)")
    ap.add_argument("--out", type=Path, default=Path("/work/px4-flights"))
    args = ap.parse_args(argv)
    stem = args.name or _stem(args)
    work = Path(tempfile.mkdtemp(prefix=f"px4-flight-{stem}-"))
    _unpack_with_topics(work)
    px4 = start_px4(work)
    try:
        link = Link(px4)
        link.open()
        flight = Flight(link)
        info = circle(flight, args) if args.kind == "circle" else excite(flight, args)
    finally:
        px4.stop()
    logs = px4.flight_logs()
    if not logs:
        raise SystemExit(f"error: PX4 wrote no flight log in {work}")
    log = logs[-1]
    args.out.mkdir(parents=True, exist_ok=True)
    dest = args.out / f"{stem}.ulg"
    shutil.copyfile(log, dest)
    meta = {
        "log": dest.name,
        "kind": args.kind,
        "command": " ".join(
            ["python benchmarks/px4_flights.py", *(sys.argv[1:] if argv is None else argv)]
        ),
        "px4": "PX4-Autopilot a70a5583931d px4_sitl_default, SIH airframe 10040",
        "logger_topics": LOGGER_TOPICS.splitlines(),
        "time_base": "t0_s, t1_s: seconds since the ULog start_timestamp; boot_*: PX4's boot clock",
        "ulog_start_boot_s": ulog_start_s(dest),
        **info,
        "windows": sidecar(flight.windows, ulog_start_s(dest)),
    }
    dest.with_suffix(".json").write_text(json.dumps(meta, indent=2) + "\n")
    print(f"{dest} ({dest.stat().st_size / 1e6:.2f} MB), sidecar {dest.with_suffix('.json')}")
    shutil.rmtree(work, ignore_errors=True)
    return 0


def _stem(args: argparse.Namespace) -> str:
    if args.kind == "excite":
        return "sih_excite"
    s = f"sih_circle_v{args.speed:g}"
    if args.step_speed:
        s += f"_to{args.step_speed:g}"
    return s.replace(".", "p")


if __name__ == "__main__":
    raise SystemExit(main())
