"""fly's latency: LOCAL_POSITION_NED received -> the matching SET_ATTITUDE_TARGET sent.

A vehicle stand-in (this process, pymavlink over UDP on 127.0.0.1) sends a HEARTBEAT and then
LOCAL_POSITION_NED samples one at a time, each after the setpoint answering the previous one
has arrived. The adapter runs in a child process, as ``fly`` does: ``Flight.pump`` receives and
decodes, ``Flight.step`` runs the law (prediction, integrals, limits), sends the setpoint and
records the row for the ULog. Two numbers per sample:

- ``in_adapter``: measured inside the adapter, from the decoded sample to the setpoint written
  to the socket (what the p99 <= 2 ms target is about), as wall time and as the adapter
  thread's CPU time (``cpu``: the work itself, without the time other processes held the core);
- ``round_trip``: measured at the stand-in, from its send to its receipt of the setpoint (adds
  two UDP hops and pymavlink encode/parse on both sides).

Baseline, same run, same machine: ``echo``, an adapter that answers each sample with a fixed
SET_ATTITUDE_TARGET through the same link (no law), the transport's floor. Printed: p50, p99
and max of each, and the ratios fly / echo.

    python benchmarks/bench_fly_latency.py [--samples 1500]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import socket
import time
from pathlib import Path

import numpy as np

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "sih_circle.yaml"


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def adapter(port: int, mode: str, n: int, out: mp.Queue) -> None:  # type: ignore[type-arg]
    """The child: ``fly``'s receive/step path (or the echo) on udpin:127.0.0.1:port."""
    from quadtune.config import load_config
    from quadtune.core.offboard import OffboardLaw
    from quadtune.mavlink import offboard as ob
    from quadtune.offboard.flight import Flight, FlyOptions

    link = ob.MavutilOffboardLink(f"udpin:127.0.0.1:{port}")
    fl = Flight(load_config(CONFIG), link, FlyOptions())
    fl.law = OffboardLaw(fl.s, fl.curve, 0.5)
    fl.law.engage(0.0)
    q = (1.0, 0.0, 0.0, 0.0)
    lat: list[float] = []
    cpu: list[float] = []
    while len(lat) < n:
        msg = fl.vehicle.pump(1.0)
        if isinstance(msg, ob.LocalPosition):
            fl.vehicle.pos = msg
            t0, c0 = time.perf_counter(), time.thread_time()
            if mode == "fly":
                fl.step(engaged=True)
            else:
                link.send_attitude_target(q, 0.5)
            lat.append(time.perf_counter() - t0)
            cpu.append(time.thread_time() - c0)
        elif msg is None:
            break
    out.put((lat, cpu))
    link.close()


def stand_in(port: int, n: int) -> list[float]:
    """The vehicle side: one sample, wait for its setpoint, repeat; round trips in s."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}", source_system=1, source_component=1
    )
    mav = conn.mav
    rtt: list[float] = []
    t_boot = time.monotonic()
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:  # until the adapter answers (it binds after spawning)
        mav.heartbeat_send(2, 12, 129, 6 << 16, 4)
        if conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2) is not None:
            break
    k = 0
    while len(rtt) < n and k < 3 * n:
        k += 1
        ms = int((time.monotonic() - t_boot) * 1000)
        ang = 0.75 * k * 0.005
        x, y = -0.65 + 0.4 * np.cos(ang), 0.6 + 0.4 * np.sin(ang)
        t0 = time.perf_counter()
        mav.local_position_ned_send(ms, x, y, -0.85, -0.3 * np.sin(ang), 0.3 * np.cos(ang), 0.0)
        msg = conn.recv_match(type="SET_ATTITUDE_TARGET", blocking=True, timeout=0.2)
        if msg is not None:
            rtt.append(time.perf_counter() - t0)
        time.sleep(0.004)  # about 100 Hz between samples, as fly requests them
        if k % 100 == 0:
            mav.heartbeat_send(2, 12, 129, 6 << 16, 4)
    conn.close()
    return rtt


def run(mode: str, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    port = _free_port()
    ctx = mp.get_context("spawn")
    q: mp.Queue = ctx.Queue()  # type: ignore[type-arg]
    child = ctx.Process(target=adapter, args=(port, mode, n, q))
    child.start()
    rtt = stand_in(port, n)
    lat, cpu = q.get(timeout=30)
    child.join(10)
    return np.array(lat) * 1e3, np.array(rtt) * 1e3, np.array(cpu) * 1e3


def _stats(a: np.ndarray) -> str:
    p50, p99, mx = np.percentile(a, [50, 99, 100])
    return f"p50 {p50:7.3f}  p99 {p99:7.3f}  max {mx:7.3f} ms  (n={a.size})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1500)
    args = ap.parse_args()
    echo_in, echo_rt, echo_cpu = run("echo", args.samples)
    fly_in, fly_rt, fly_cpu = run("fly", args.samples)
    print(f"{'echo in_adapter':18s} {_stats(echo_in)}")
    print(f"{'fly  in_adapter':18s} {_stats(fly_in)}")
    print(f"{'echo cpu':18s} {_stats(echo_cpu)}")
    print(f"{'fly  cpu':18s} {_stats(fly_cpu)}")
    print(f"{'echo round_trip':18s} {_stats(echo_rt)}")
    print(f"{'fly  round_trip':18s} {_stats(fly_rt)}")
    p99 = np.percentile(fly_in, 99)
    print(f"fly in_adapter p99 {p99:.3f} ms: target <= 2 ms {'met' if p99 <= 2.0 else 'NOT met'}")
    pairs = (
        ("in_adapter", fly_in, echo_in),
        ("cpu", fly_cpu, echo_cpu),
        ("round_trip", fly_rt, echo_rt),
    )
    for name, a, b in pairs:
        r50 = np.percentile(a, 50) / np.percentile(b, 50)
        r99 = np.percentile(a, 99) / np.percentile(b, 99)
        print(f"ratio fly/echo {name}: p50 x{r50:.2f}, p99 x{r99:.2f}")


if __name__ == "__main__":
    main()
