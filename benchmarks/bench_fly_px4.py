"""Tracking on a real PX4 SITL (SIH): the law against stock PX4's position control, same run.

Boots PX4 (``tests/helpers/px4_sitl.py``: ``../shared/px4-sitl`` or ``QUADTUNE_PX4_SITL``), then
for each flight boots a fresh PX4 and runs ``quadtune fly sih_circle --takeoff 0.85 --duration D
--land`` (``--baseline px4-position`` for stock PX4). The numbers are computed from PX4's own
ULog with pyulog and numpy, independently of quadtune's analyze:

- the engaged window: from the first ``offboard_control_mode`` sample with ``attitude`` set
  (the law) or the first ``trajectory_setpoint`` with a finite velocity (the baseline) to the
  first change of ``vehicle_status.nav_state`` out of OFFBOARD; steady from 10 s after its start;
- ``est_rms_m``: RMS over the steady window of | |p_xy - c| - r | with p from
  ``vehicle_local_position`` (the EKF2 estimate the controllers fly on), c and r the circle's
  centre and radius in the local frame;
- ``truth_rms_m``: the same with p from ``vehicle_local_position_groundtruth`` (SIH's truth)
  expressed in EKF2's local frame: SIH's local frame has its origin at SIH's home, EKF2's at
  its own ``ref_lat``/``ref_lon`` (set from a GPS fix, 0.19-0.31 m from SIH's home in the
  flights measured, differing between boots), so the truth is shifted by the difference of
  the two origins
  (``origin_offset_m``, north and east, an equirectangular projection with PX4's earth radius:
  exact to far below a millimetre over 0.3 m); what is left is the estimate's real error and
  the controller's;
- ``truth_local_rms_m``: the truth in SIH's own local frame as logged, compared with the circle
  in EKF2's frame directly: it adds the two origins' difference;
- ``speed_frac``: the mean along-circle speed of the estimate over v_ref.

Usage: python benchmarks/bench_fly_px4.py [--duration 40] [--speed 0.3] [--set key=value ...]
Prints one line per flight and the ratios law / stock for estimate and truth.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from helpers.px4_sitl import start_px4  # noqa: E402

CENTRE_NE_M = np.array([-0.65, 0.6])
RADIUS_M = 0.4
OFFBOARD = 14
STEADY_AFTER_S = 10.0
EARTH_RADIUS_M = 6371000.0  # PX4's CONSTANTS_RADIUS_OF_EARTH


def origin_offset_m(est: dict, truth: dict) -> tuple[float, float]:
    """(north, east) in m from EKF2's local origin to SIH's, so that ``truth + offset`` is in
    EKF2's frame: the two ``ref_lat``/``ref_lon`` (EKF2's last finite one) projected with
    PX4's earth radius. (0, 0) when EKF2 never set a global origin (external vision only, as
    ``bench_fly_mocap.py`` flies it: its frame is then the vision frame, SIH's own)."""
    finite = np.isfinite(est["ref_lat"]) & np.isfinite(est["ref_lon"])
    if not finite.any():
        return 0.0, 0.0
    lat_e, lon_e = est["ref_lat"][finite][-1], est["ref_lon"][finite][-1]
    lat_t, lon_t = truth["ref_lat"][-1], truth["ref_lon"][-1]
    north = math.radians(lat_t - lat_e) * EARTH_RADIUS_M
    east = math.radians(lon_t - lon_e) * math.cos(math.radians(lat_e)) * EARTH_RADIUS_M
    return float(north), float(east)


def px4_numbers(log: Path, law: bool, v_ref: float, align: bool = True) -> dict[str, float]:
    from pyulog import ULog

    u = ULog(str(log))
    d = {x.name: x.data for x in u.data_list if x.multi_id == 0}
    st = d["vehicle_status"]
    tst, nav = st["timestamp"] / 1e6, st["nav_state"]

    def in_offboard(t: np.ndarray) -> np.ndarray:
        i = np.clip(np.searchsorted(tst, t, side="right") - 1, 0, len(nav) - 1)
        return np.asarray(nav[i] == OFFBOARD)

    if law:
        ocm = d["offboard_control_mode"]
        t_ocm = ocm["timestamp"] / 1e6
        t0 = t_ocm[np.flatnonzero((ocm["attitude"] == 1) & in_offboard(t_ocm))[0]]
    else:  # the first velocity setpoint in OFFBOARD (fly's take-off sends positions only)
        ts = d["trajectory_setpoint"]
        t_ts = ts["timestamp"] / 1e6
        t0 = t_ts[np.flatnonzero(np.isfinite(ts["velocity[0]"]) & in_offboard(t_ts))[0]]
    out = [t for t, n in zip(tst, nav, strict=True) if t > t0 and n != OFFBOARD]
    t1 = out[0] if out else tst[-1]
    res: dict[str, float] = {"engaged_s": t1 - t0}
    # with external vision (the mocap bench) EKF2's frame is the vision frame, SIH's own
    shift = (
        origin_offset_m(d["vehicle_local_position"], d["vehicle_local_position_groundtruth"])
        if align
        else (0.0, 0.0)
    )
    res["origin_offset_north_m"], res["origin_offset_east_m"] = shift
    for key, topic, off in (
        ("est", "vehicle_local_position", (0.0, 0.0)),
        ("truth", "vehicle_local_position_groundtruth", shift),
        ("truth_local", "vehicle_local_position_groundtruth", (0.0, 0.0)),
    ):
        p = d[topic]
        t = p["timestamp"] / 1e6
        m = (t >= t0 + STEADY_AFTER_S) & (t <= t1)
        rel = np.c_[p["x"][m] + off[0], p["y"][m] + off[1]] - CENTRE_NE_M
        res[f"{key}_rms_m"] = float(np.sqrt(np.mean((np.hypot(*rel.T) - RADIUS_M) ** 2)))
        if key == "est":
            v = np.c_[p["vx"][m], p["vy"][m]]
            tang = np.c_[-rel[:, 1], rel[:, 0]] / np.hypot(*rel.T)[:, None]
            res["speed_frac"] = float(np.mean(np.abs((v * tang).sum(axis=1)))) / v_ref
    return res


def fly_once(
    work: Path,
    name: str,
    duration: float,
    extra: list[str],
    px4_params: tuple[str, ...] = (),
    mocap_noise_m: float | None = None,
) -> dict[str, float]:
    """One flight on a fresh PX4; with ``mocap_noise_m`` SIH's truth is fed back as vision."""
    px4 = start_px4(work / name, *px4_params)
    bridge = None
    if mocap_noise_m is not None:
        from mocap_bridge import MocapBridge

        bridge = MocapBridge(px4.truth_port, 14280 + px4.instance, px4.system_id, mocap_noise_m)
        bridge.start()
    try:
        cmd = [sys.executable, "-m", "quadtune.cli", "fly", "sih_circle", "--connect"]
        cmd += [px4.offboard_url, "--takeoff", "0.85", "--duration", str(duration), "--land"]
        cmd += ["--ulog", str(work / f"{name}-fly.ulg"), "--json", *extra]
        run = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
        doc = json.loads(run.stdout) if run.stdout.strip() else {}
        if run.returncode != 0:
            print(f"{name}: fly exit {run.returncode}\n{run.stderr[-2000:]}", file=sys.stderr)
    finally:
        if bridge is not None:
            bridge.close()
        px4.stop()
    log = max(px4.logs(), key=lambda p: p.stat().st_size)
    v_ref = float(doc.get("tracking", {}).get("v_ref_m_s", 0.3))
    res = px4_numbers(log, "--baseline" not in extra, v_ref, align=mocap_noise_m is None)
    res["exit_code"] = run.returncode
    res["fly_steady_rms_xy_m"] = (
        doc.get("tracking", {}).get("steady", {}).get("rms_xy_m", float("nan"))
    )
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=40.0)
    ap.add_argument("--speed", type=float, default=0.3)
    ap.add_argument("--set", action="append", default=[], help="config override for the law")
    a = ap.parse_args()
    speed = ["--set", f"movement.v_ref_m_s={a.speed}"]
    law_sets = [x for kv in a.set for x in ("--set", kv)]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        law = fly_once(work, "law", a.duration, speed + law_sets)
        base = fly_once(work, "stock", a.duration, [*speed, "--baseline", "px4-position"])
    for name, r in (("law", law), ("stock px4", base)):
        print(
            f"{name:10s} v_ref {a.speed:.2f} m/s: estimate RMS {r['est_rms_m']:.3f} m, "
            f"truth RMS {r['truth_rms_m']:.3f} m (in SIH's local frame "
            f"{r['truth_local_rms_m']:.3f} m), speed {100 * r['speed_frac']:.0f} % of v_ref, "
            f"engaged {r['engaged_s']:.1f} s, exit {r['exit_code']}"
        )
    print(
        f"origins: SIH's is {law['origin_offset_north_m']:+.3f} m north, "
        f"{law['origin_offset_east_m']:+.3f} m east of EKF2's (law flight)"
    )
    print(
        f"law / stock: estimate {law['est_rms_m'] / base['est_rms_m']:.2f}, "
        f"truth {law['truth_rms_m'] / base['truth_rms_m']:.2f} "
        f"(in SIH's local frame {law['truth_local_rms_m'] / base['truth_local_rms_m']:.2f})"
    )


if __name__ == "__main__":
    main()
