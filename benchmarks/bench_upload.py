"""Benchmark ``quadtune upload`` against MAVSDK's ParamServer on loopback.

Run: ``python benchmarks/bench_upload.py [--runs N] [--seed S]``.

Each run is a full upload of the default map (every mapped parameter changes, because runs
alternate between two configs): connect, read of the mapped names, checks, diff, backup, write,
read-back, verify. Every run is also checked against the peer's own view of its parameters.

Cases and baselines, in the same run:

- **PX4-like**: the peer holds 900 more parameters (921 in all, as many as PX4) behind the
  relay pacing PARAM_VALUE at 1,000 per second, as PX4 SITL streams them. Target: 0.5 s from
  the first heartbeat to verified. Baseline: the previous procedure (the whole list fetched
  before writing and again to verify), run here on the same peer and relay.
- a clean loopback with the 21-parameter peer (target 0.5 s);
- 20 % loss both ways (target 3 s), and the same code with a fixed 0.25 s retry interval instead
  of the adaptive one (a typical fixed ground-station retry), to show what the adaptation buys.

The heartbeat wait is printed separately: the peer sends HEARTBEAT at 1 Hz, so connecting costs
0–1 s of waiting for the next one, whatever the client does.
"""

from __future__ import annotations

import argparse
import statistics
import struct
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
TESTS = HERE.parent / "tests"
sys.path.insert(0, str(TESTS))

from helpers.peers import ParamServerPeer  # noqa: E402
from helpers.udp_relay import Faults, UdpRelay  # noqa: E402

from quadtune.commands.upload import upload_config  # noqa: E402
from quadtune.mavlink import paramfile  # noqa: E402
from quadtune.mavlink.parammap import load_param_map  # noqa: E402
from quadtune.mavlink.upload import UploadOptions  # noqa: E402

CONFIGS = [
    "gains: {k_f: 2.5, k_z: 1.3}\ntrim: {torque_frd_nm: [0.001, -0.002, 0.0005], "
    "hover_thrust: 0.42}\nmovement: {z_ref_m: 0.85, v_ref_m_s: 0.3, direction: ccw}\n",
    "gains: {k_f: 1.5, k_z: 1.1, alpha_f: 1.9, alpha_z: 1.2, alpha_v: 2.5, k_roll: 4.5, "
    "k_pitch: 4.5, k_yaw: 4.5, alpha_roll: 4.6, alpha_pitch: 4.6, alpha_yaw: 4.6}\n"
    "trim: {torque_frd_nm: [-0.001, 0.002, -0.0005], hover_thrust: 0.45}\n"
    "movement: {z_ref_m: 1.0, v_ref_m_s: 0.4, direction: cw}\n",
]
TARGET_CLEAN_S, TARGET_LOSSY_S, TARGET_PX4_S = 0.5, 3.0, 0.5
PX4_EXTRA, PX4_PACE_PER_S = 900, 1000.0


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def check_peer(peer: ParamServerPeer, cfg_path: Path) -> bool:
    """True if the peer holds exactly the values of ``cfg_path`` for every mapped name."""
    from quadtune.config import load_config
    from quadtune.mavlink.parammap import plan_from_config
    from quadtune.mavlink.params import REAL32

    planned, _ = plan_from_config(load_config(cfg_path), load_param_map())
    dump = peer.dump()
    return all(
        dump[p.name] == (f32(p.value) if p.param_type == REAL32 else p.value) for p in planned
    )


def full_list_upload(url: str, cfg: Path, backup: Path) -> float:
    """The previous procedure, as the baseline: the whole list before writing and again to
    verify. Seconds from the first heartbeat to verified (the backup written, as now)."""
    from quadtune.config import load_config
    from quadtune.mavlink.link import MavutilLink
    from quadtune.mavlink.parammap import check_against_vehicle, diff, plan_from_config
    from quadtune.mavlink.params import connect, decode, fetch_all, same_value, set_param

    planned, _ = plan_from_config(load_config(cfg), load_param_map())
    link = MavutilLink(url)
    try:
        s = connect(link, 2.0)
        t0 = time.perf_counter()
        current = fetch_all(s)
        check_against_vehicle(planned, current)
        changes = diff(planned, current)
        entries = [paramfile.ParamEntry(1, 1, p.name, decode(current[p.name].raw, p.param_type),
                                        p.param_type) for p in planned]  # fmt: skip
        paramfile.write(backup, entries)
        for c in changes:
            if c.changed:
                set_param(s, c.name, c.new, c.param_type)
        now = fetch_all(s)
        ok = all(same_value(decode(now[p.name].raw, p.param_type), p.value, p.param_type)
                 for p in planned)  # fmt: skip
        if not ok:
            raise SystemExit("baseline: not verified")
        return time.perf_counter() - t0
    finally:
        link.close()


def px4_like(tmp: Path, cfgs: list[Path], runs: int) -> tuple[float, float]:
    """Median seconds from the first heartbeat to verified: (now, the full-list baseline)."""
    peer = ParamServerPeer(("--extra", str(PX4_EXTRA)), tmp / "peer900.log")
    try:
        with UdpRelay(peer.port, pace_per_s=PX4_PACE_PER_S) as relay:
            rows = run_case("PX4-like", relay.url, peer, cfgs, runs, None)
            now = [r["after_connect"] for r in rows]
            base = []
            for i in range(runs):
                base.append(full_list_upload(relay.url, cfgs[i % 2], tmp / f"base{i}.params"))
                if not check_peer(peer, cfgs[i % 2]):
                    raise SystemExit("baseline: the peer does not hold the values")
    finally:
        peer.stop()
    med_now, med_base = statistics.median(now), statistics.median(base)
    print(
        f"{'PX4-like (921 params, 1k/s)':<28}  upload {med_now * 1e3:7.1f} ms "
        f"(worst {max(now) * 1e3:7.1f})  full-list baseline {med_base * 1e3:7.1f} ms "
        f"(worst {max(base) * 1e3:7.1f})"
    )
    return med_now, med_base


def run_case(label: str, url: str, peer: ParamServerPeer, cfgs: list[Path], runs: int,
             retry_s: float | None) -> list[dict[str, float]]:  # fmt: skip
    rows = []
    for i in range(runs):
        cfg = cfgs[i % 2]
        opts = UploadOptions(
            timeout_s=3.0, retry_s=retry_s, backup_path=cfg.with_suffix(".bak"), force=True
        )
        t0 = time.perf_counter()
        res = upload_config(cfg, url, options=opts)
        wall = time.perf_counter() - t0
        ok = res.verified and res.error is None and check_peer(peer, cfg)
        if not ok:
            raise SystemExit(f"{label}: run {i} not verified: {res.errors}")
        n = len(res.written)
        rows.append({
            "wall": wall,
            "connect": res.timings_s["connect"],
            "after_connect": res.timings_s["total"] - res.timings_s["connect"],
            "write": res.timings_s["write"],
            "per_param": res.timings_s["write"] / n,
            "rtt_median": statistics.median(res.rtt_s) if res.rtt_s else float("nan"),
            "resent": res.link_stats["resent"],
            "n": n,
        })  # fmt: skip
        last = res.per_param_s
    print(f"{label}: per-parameter write round trip of the last run, retries included (ms):")
    print("  " + "  ".join(f"{k}={v * 1e3:.2f}" for k, v in last.items()))
    return rows


def summarise(label: str, rows: list[dict[str, float]], target: float) -> float:
    med = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
    worst = max(r["after_connect"] for r in rows)
    print(
        f"{label:<28} {int(med['n']):>3} params  upload {med['after_connect'] * 1e3:7.1f} ms "
        f"(worst {worst * 1e3:7.1f})  per-param {med['per_param'] * 1e3:6.2f} ms  "
        f"RTT {med['rtt_median'] * 1e3:5.2f} ms  resent {med['resent']:4.0f}  "
        f"heartbeat wait {med['connect'] * 1e3:6.0f} ms  wall {med['wall'] * 1e3:7.1f} ms"
    )
    return med["after_connect"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=6)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    print(f"mapped parameters: {len(load_param_map())}; runs per case: {a.runs}; medians")
    with tempfile.TemporaryDirectory() as tmp:
        cfgs = []
        for i, text in enumerate(CONFIGS):
            p = Path(tmp) / f"bench{i}.yaml"
            p.write_text(text)
            cfgs.append(p)
        px4_now, px4_base = px4_like(Path(tmp), cfgs, a.runs)
        peer = ParamServerPeer((), Path(tmp) / "peer.log")
        try:
            clean = summarise("loopback", run_case("loopback", peer.url, peer, cfgs, a.runs,
                                                   None), TARGET_CLEAN_S)  # fmt: skip
            loss = Faults(drop=0.2)
            with UdpRelay(peer.port, up=loss, down=Faults(drop=0.2), seed=a.seed) as relay:
                rows = run_case("20% loss", relay.url, peer, cfgs, a.runs, None)
                lossy = summarise("relay 20% loss, adaptive", rows, TARGET_LOSSY_S)
                lossy_wall = statistics.median(r["wall"] for r in rows)
                rows = run_case("20% loss fixed", relay.url, peer, cfgs, a.runs, 0.25)
                fixed = summarise("relay 20% loss, fixed 0.25s", rows, TARGET_LOSSY_S)
                print(f"relay dropped {relay.stats.dropped} of {relay.stats.seen} datagrams")
        finally:
            peer.stop()
    print()
    print(f"PX4-like upload / target {TARGET_PX4_S} s      = {px4_now / TARGET_PX4_S:.3f}")
    print(f"PX4-like upload / full-list baseline = {px4_now / px4_base:.3f}")
    print(f"loopback upload / target {TARGET_CLEAN_S} s      = {clean / TARGET_CLEAN_S:.3f}")
    print(f"20% loss upload / target {TARGET_LOSSY_S} s       = {lossy / TARGET_LOSSY_S:.3f}")
    print(
        f"20% loss wall incl. heartbeat / {TARGET_LOSSY_S} s  = {lossy_wall / TARGET_LOSSY_S:.3f}"
    )
    print(f"20% loss adaptive / fixed 0.25 s retry  = {lossy / fixed:.3f}")
    print("every run verified by reading the values back and by the peer's own dump")


if __name__ == "__main__":
    main()
