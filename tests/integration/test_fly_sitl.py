"""``quadtune fly`` end to end against ``quadtune sitl`` over real UDP (subprocesses, free ports).

One stand-in at ``--speed 3`` carries a sequence of flights, each a ``quadtune fly`` process:
the law after ``--takeoff`` until the stand-in drops the position stream at 40 s of simulated
time (steady cross-track from ``analyze`` on the sitl's own ULog, then the stream-loss stop),
the stock-PX4-like baseline on the same circle (stopped by ``--duration``), a live upload to
the running adapter followed by a pilot takeover from the ground-station port (its notice
latency measured), the fence, Ctrl-C (flying on ODOMETRY) and a held tilt limit. About 60-85 s
of wall time in all on a busy machine. The 1.5 m/s speed scenario is measured, with and without
prediction, by ``benchmarks/bench_fly_sitl.py``.
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from helpers.peers import free_udp_port
from helpers.sitl_client import ROOT, SitlProcess

SPEED = 3.0
CONFIG = ROOT / "configs" / "sih_circle.yaml"
SETTLE_SIM_S = 8.0  # "steady": from 8 s of simulated time after engagement
DROP_S, DROP_END_S = 40.0, 42.0  # the stand-in's position dropout (simulated s)


class Fly:
    """``quadtune fly sih_circle --connect udpin:...`` as a subprocess; stderr collected."""

    def __init__(self, port: int, tmp: Path, name: str, *args: str) -> None:
        self.ulog = tmp / f"{name}.ulg"
        cmd = [
            sys.executable,
            "-m",
            "quadtune.cli",
            "fly",
            str(CONFIG),
            "--connect",
            f"udpin:127.0.0.1:{port}",
            "--ulog",
            str(self.ulog),
            "--json",
            *args,
        ]
        self.proc = subprocess.Popen(
            cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        self.err: list[str] = []
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.err.append(line.rstrip("\n"))

    def wait_for(self, text: str, timeout_s: float = 40.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not any(text in line for line in self.err):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise AssertionError(f"fly never said {text!r}:\n" + "\n".join(self.err))
            time.sleep(0.01)

    def result(self, timeout_s: float = 60.0) -> tuple[int, dict[str, Any]]:
        out, _ = self.proc.communicate(timeout=timeout_s)
        self._t.join(2.0)
        assert out.strip(), "\n".join(self.err)
        return self.proc.returncode, json.loads(out)


def _sim_window(sitl_segments: list[dict[str, Any]], k: int, end_s: float | None = None) -> str:
    """The k-th OFFBOARD segment of the sitl's log from SETTLE_SIM_S after it began."""
    seg = [s for s in sitl_segments if s["mode"] == "OFFBOARD"][k]
    t1 = seg["t1_s"] - 0.05 if end_s is None else min(end_s, seg["t1_s"])
    return f"{seg['t0_s'] + SETTLE_SIM_S:.3f}:{t1:.3f}"


def _analyze(ulog: Path, *args: str) -> dict[str, Any]:
    from typer.testing import CliRunner

    from quadtune.cli import app

    res = CliRunner().invoke(app, ["analyze", str(ulog), "--config", str(CONFIG), "--json", *args])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)  # type: ignore[no-any-return]


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Run the sequence once; every test below reads its part."""
    tmp = tmp_path_factory.mktemp("fly_sitl")
    sitl = SitlProcess(tmp, "--speed", str(SPEED), "--drop-position", f"{DROP_S}:{DROP_END_S}")
    port = sitl.offboard_port
    sitl.offboard.close()  # fly binds the off-board port itself, as it would PX4's 14540
    out: dict[str, Any] = {"tmp": tmp}
    try:
        f = Fly(port, tmp, "law", "--takeoff", "0.85", "--duration", "120")
        out["law"] = f.result()
        sitl.gcs.wait(  # the stream is back (LOCAL_POSITION_NED at 1 Hz on the GCS link)
            lambda c: (
                "LOCAL_POSITION_NED" in c.latest
                and c.latest["LOCAL_POSITION_NED"].time_boot_ms > DROP_END_S * 1000 + 200
            ),
            60.0,
            "the position stream after the dropout",
        )
        f = Fly(port, tmp, "baseline", "--baseline", "px4-position", "--duration", "5")
        out["baseline"] = f.result()
        serve = free_udp_port()
        f = Fly(port, tmp, "live", "--serve", f"udpin:127.0.0.1:{serve}", "--duration", "60")
        f.wait_for("engaged")
        up = subprocess.run(
            [
                sys.executable,
                "-m",
                "quadtune.cli",
                "upload",
                str(CONFIG),
                "--connect",
                f"udpout:127.0.0.1:{serve}",
                "--component",
                "191",
                "--allow-armed",
                "--yes",
                "--backup",
                str(tmp / "live.params"),
                "--set",
                "gains.k_f=3.0",
                "--set",
                "gains.alpha_f=3.0",
                "--json",
            ],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )
        out["upload"] = (up.returncode, json.loads(up.stdout) if up.stdout.strip() else up.stderr)
        time.sleep(0.5)
        sitl.gcs.pump(0.1)
        t_send = time.time()
        sitl.gcs.set_mode(3)  # POSCTL from the ground-station port: the pilot takes over
        out["takeover_sent_unix_s"] = t_send
        out["live"] = f.result()
        f = Fly(
            port,
            tmp,
            "fence",
            "--set",
            "offboard.fence_height_m=[0.2,1.2]",
            "--set",
            "movement.z_ref_m=1.5",
        )  # the law climbs out of the band
        out["fence"] = f.result()
        f = Fly(
            port, tmp, "sigint", "--duration", "60", "--set", "offboard.position_source=odometry"
        )
        f.wait_for("engaged")
        time.sleep(0.5)
        f.proc.send_signal(signal.SIGINT)
        out["sigint"] = f.result()
        f = Fly(
            port,
            tmp,
            "limit",
            "--set",
            "controller.tilt_max_deg=3",
            "--set",
            "movement.v_ref_m_s=1.0",
        )  # 3 deg cannot give alpha_v * 1 m/s
        out["limit"] = f.result()
    finally:
        code, doc = sitl.stop()
    out["sitl"] = (code, doc)
    out["sitl_analysis"] = _analyze(Path(doc["ulog"]))
    return out


def test_the_law_meets_1_cm_steady_and_beats_the_stock_px4_baseline(flights) -> None:  # type: ignore[no-untyped-def]
    _, law = flights["law"]
    assert law["simulator"] and law["hover_thrust_source"] == "vehicle MPC_THR_HOVER"
    assert law["setpoint_rate_hz"] >= 50.0
    code, base = flights["baseline"]
    assert code == 0 and base["stop_reason"] == "duration", base
    ulog = Path(flights["sitl"][1]["ulog"])
    segs = flights["sitl_analysis"]["segments"]
    # OFFBOARD segments: [takeoff climb, law, baseline, live, fence, sigint, limit]
    law_doc = _analyze(ulog, "--window", _sim_window(segs, 1, DROP_S - 0.05))
    base_doc = _analyze(ulog, "--window", _sim_window(segs, 2))
    print(
        f"steady RMS cross-track: law {law_doc['rms_xy_m']:.4f} m, "
        f"baseline {base_doc['rms_xy_m']:.4f} m"
    )
    assert law_doc["n_samples"] > 100 and base_doc["n_samples"] > 100
    assert law_doc["rms_xy_m"] <= 0.01
    assert base_doc["rms_xy_m"] > 2 * law_doc["rms_xy_m"]


def test_upload_reaches_the_running_law_and_is_read_back(flights) -> None:  # type: ignore[no-untyped-def]
    code, up = flights["upload"]
    assert code == 0, up
    assert up["target"] == {"system": 1, "component": 191}
    assert up["verified"] is True and sorted(up["written"]) == ["TRJ_A_F", "TRJ_K_F"]
    _, live = flights["live"]
    changes = {c["name"]: c for c in live["param_changes"]}
    assert changes["TRJ_K_F"]["accepted"] and changes["TRJ_K_F"]["new"] == pytest.approx(3.0)
    assert live["gains_at_stop"]["k_f"] == pytest.approx(3.0)
    assert live["gains_at_stop"]["alpha_f"] == pytest.approx(3.0)


def test_pilot_takeover_from_the_gcs_port_is_noticed_within_one_heartbeat(flights) -> None:  # type: ignore[no-untyped-def]
    code, live = flights["live"]
    assert code == 12 and live["stop_reason"] == "mode_change", live
    assert live["mode_at_stop"] == "POSCTL" and live["hold_confirmed"] is None
    latency = live["stop_unix_s"] - flights["takeover_sent_unix_s"]
    interval = 1.0 / (10.0 * SPEED)  # HEARTBEAT at the requested 10 Hz of simulated time
    print(
        f"takeover notice latency {latency * 1e3:.1f} ms (heartbeat interval "
        f"{interval * 1e3:.0f} ms)"
    )
    # one interval, plus 100 ms for two processes and UDP on a loaded 2-core machine
    assert 0.0 < latency <= interval + 0.1


def test_fence_limit_and_ctrl_c_stop_with_their_codes_and_hold(flights) -> None:  # type: ignore[no-untyped-def]
    code, lim = flights["limit"]
    assert (code, lim["stop_reason"]) == (16, "limit") and lim["hold_confirmed"] is True
    m = re.fullmatch(r"(tilt|thrust) limit active for (\d+\.\d+) s", lim["stop_detail"])
    assert m is not None and m.group(1) == "tilt", lim["stop_detail"]
    assert 1.0 <= float(m.group(2)) <= 1.2  # limit_stop_s, on the vehicle's sample clock
    code, fence = flights["fence"]
    assert (code, fence["stop_reason"]) == (15, "fence") and "height" in fence["stop_detail"]
    assert fence["hold_confirmed"] is True
    code, sig = flights["sigint"]
    assert (code, sig["stop_reason"], sig["stop_detail"]) == (130, "interrupted", "SIGINT received")
    assert sig["hold_confirmed"] is True
    # it flew on ODOMETRY, which the stand-in sends only when asked (SET_MESSAGE_INTERVAL)
    assert sig["position_source"] == "odometry" and sig["position_rate_hz"] > 50.0
    events = [e["text"] for e in flights["sitl"][1]["events"]]
    assert any("AUTO_LOITER" in t for t in events)


def test_position_stream_loss_stops_after_the_timeout_and_holds(flights) -> None:  # type: ignore[no-untyped-def]
    code, law = flights["law"]
    assert (code, law["stop_reason"]) == (13, "stream_lost"), law
    assert law["hold_confirmed"] is True and law["engaged_s"] > 5.0
