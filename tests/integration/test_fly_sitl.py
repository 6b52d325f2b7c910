"""``quadtune fly`` end to end against ``quadtune sitl`` over real UDP (subprocesses, free ports).

Two stand-ins at ``--speed 3`` run side by side, each carrying a sequence of ``quadtune fly``
processes. A: the law after ``--takeoff`` until the stand-in drops the position stream at 48 s
of simulated time (steady cross-track from ``analyze`` on the sitl's own ULog, then the
stream-loss stop), the stock-PX4-like baseline on the same circle (``--duration``), a live
upload to the running adapter followed by a pilot takeover from the ground-station port (its
notice latency measured, and the stand-in's record of setpoint arrivals showing nothing after
the notice), and a held tilt limit. B: engagement refused on the ground, ``--takeoff`` into the
fence, ``--wait-for-pilot`` engaged by the ground station, an estimate made invalid and the
setpoint uplink cut with MAV_CMD_INJECT_FAILURE from the ground-station port, and Ctrl-C on
ODOMETRY. About 40 s of wall time in all on a busy 2-core machine. The 1.5 m/s speed scenario
is measured, with and without prediction, by ``benchmarks/bench_fly_sitl.py``.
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
from helpers.timing import scaled_s

SPEED = 3.0
# Stand-in A models a vehicle with an RC (POSCTL in flight), HOLD (a global position, as with
# run-sih --stock) and an ideal estimate, so the law's own precision shows; stand-in B has HOLD
# and PX4 SIH's estimate error. The default run-sih setup (HOLD refused, so AUTO_LAND) is flown
# against real PX4 in test_fly_px4.py and compared with the stand-in in test_standin_vs_px4.py.
STANDIN_A = ("--setup", "stock", "--estimator", "ideal", "--manual-control",
             "--set", "sitl.px4.COM_RC_IN_MODE=0")  # fmt: skip  # RC admitted
STANDIN_B = ("--setup", "stock")
CONFIG = ROOT / "configs" / "sih_circle.yaml"
SETTLE_SIM_S = 8.0  # "steady" for the law: from 8 s of simulated time after engagement
TAKEOFF_SIM_S = 10.0  # arming, the climb to 0.85 m and 1 s settled, in simulated time
BASE_SETTLE_SIM_S = 5.0  # PX4's position loop settles on the circle within 5 s
DROP_S, DROP_END_S = 48.0, 50.0  # the stand-in's position dropout (simulated s)
INJECT_FAILURE, GPS, UPLINK, OK, OFF = 420, 4, 105, 0, 1  # MAV_CMD_INJECT_FAILURE


class Fly:
    """``quadtune fly sih_circle --connect udpin:...`` as a subprocess; stderr collected."""

    def __init__(self, port: int, tmp: Path, name: str, *args: str) -> None:
        self.ulog = tmp / f"{name}.ulg"
        if name != "law":  # only the law's flight tests stream loss (at the default 0.3 s);
            # elsewhere a process starved for 0.3 s on a loaded 2-core machine is not the test
            args = ("--set", "offboard.stream_timeout_s=1.0", *args)
        # a starved stand-in shows a granted mode late: its confirmation window scales with load
        args = ("--set", f"offboard.mode_confirm_s={min(120.0, scaled_s(3.0)):.1f}", *args)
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


def _sim_window(
    sitl_segments: list[dict[str, Any]], k: int, end_s: float | None = None, settle_s: float = 8.0
) -> str:
    """The k-th OFFBOARD segment of the sitl's log from ``settle_s`` after it began."""
    seg = [s for s in sitl_segments if s["mode"] == "OFFBOARD"][k]
    t1 = seg["t1_s"] - 0.05 if end_s is None else min(end_s, seg["t1_s"])
    return f"{seg['t0_s'] + settle_s:.3f}:{t1:.3f}"


def _analyze(ulog: Path, *args: str) -> dict[str, Any]:
    from typer.testing import CliRunner

    from quadtune.cli import app

    res = CliRunner().invoke(app, ["analyze", str(ulog), "--config", str(CONFIG), "--json", *args])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)  # type: ignore[no-any-return]


def _upload(serve: int, tmp: Path) -> tuple[int, Any]:
    up = subprocess.run(
        [
            sys.executable, "-m", "quadtune.cli", "upload", str(CONFIG),
            "--connect", f"udpout:127.0.0.1:{serve}", "--component", "191", "--allow-armed",
            "--yes", "--backup", str(tmp / "live.params"),
            "--set", "gains.k_f=3.5", "--set", "gains.alpha_f=3.5", "--json",
        ],
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    return up.returncode, json.loads(up.stdout) if up.stdout.strip() else up.stderr


def _sequence_a(tmp: Path, out: dict[str, Any]) -> None:
    """The law to 1 cm and its stream loss, the baseline, a live upload and the takeover."""
    sitl = SitlProcess(
        tmp, "--speed", str(SPEED), "--drop-position", f"{DROP_S}:{DROP_END_S}", *STANDIN_A
    )
    port = sitl.offboard_port
    sitl.offboard.close()  # fly binds the off-board port itself, as it would PX4's 14540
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
        # --duration is the wall clock; on a starved machine the stand-in's simulated time runs
        # slower than --speed, so the baseline gets longer to cover BASE_SETTLE_SIM_S and more
        base_s = f"{scaled_s(4.0):.1f}"
        f = Fly(port, tmp, "baseline", "--baseline", "px4-position", "--duration", base_s)
        out["baseline"] = f.result()
        serve = free_udp_port()
        f = Fly(port, tmp, "live", "--serve", f"udpin:127.0.0.1:{serve}", "--duration", "60")
        f.wait_for("engaged")
        out["upload"] = _upload(serve, tmp)
        time.sleep(0.3)
        sitl.gcs.pump(0.1)
        t_send = time.time()
        sitl.gcs.set_mode(3)  # POSCTL from the ground-station port: the pilot takes over
        out["takeover_sent_unix_s"] = t_send
        out["live"] = f.result()
        out["live_exit_unix_s"] = time.time()
        f = Fly(port, tmp, "limit", "--set", "controller.tilt_max_deg=3",
                "--set", "movement.v_ref_m_s=1.0")  # fmt: skip  # 3 deg cannot give 1 m/s
        out["limit"] = f.result()
    finally:
        out["sitl_a"] = sitl.stop()


def _sequence_b(tmp: Path, out: dict[str, Any]) -> None:
    """Refusals, the fence, the pilot engaging, an invalid estimate and Ctrl-C."""
    sitl = SitlProcess(tmp, "--speed", str(SPEED), *STANDIN_B)
    port, gcs = sitl.offboard_port, sitl.gcs
    sitl.offboard.close()
    try:
        out["grounded"] = Fly(port, tmp, "grounded", "--duration", "5").result()
        f = Fly(port, tmp, "fence", "--takeoff", "0.85",
                "--set", "offboard.fence_height_m=[0.2,1.2]",
                "--set", "movement.z_ref_m=1.5")  # fmt: skip  # the law climbs out of the band
        out["fence"] = f.result()
        f = Fly(port, tmp, "pilot", "--wait-for-pilot", "--duration", "1")
        f.wait_for("streaming setpoints")
        # the pilot selects OFFBOARD on the GCS; the sitl refuses it until 1 s of simulated
        # stream has arrived, which a starved machine may take long to deliver: ask again
        deadline = time.monotonic() + scaled_s(30.0)
        while (res := gcs.set_mode(6)) != 0 and time.monotonic() < deadline:
            time.sleep(0.2)
        out["pilot_mode_result"] = res
        out["pilot"] = f.result()
        f = Fly(port, tmp, "estimate", "--duration", "60")
        f.wait_for("engaged")
        time.sleep(0.3)
        out["estimate_inject"] = gcs.command(INJECT_FAILURE, GPS, OFF)
        out["estimate"] = f.result()
        assert gcs.command(INJECT_FAILURE, GPS, OK) == 0
        assert gcs.command(INJECT_FAILURE, UPLINK, OFF) == 0  # setpoints never arrive
        out["refused"] = Fly(port, tmp, "refused", "--duration", "5").result()
        assert gcs.command(INJECT_FAILURE, UPLINK, OK) == 0
        f = Fly(port, tmp, "sigint", "--duration", "60", "--set",
                "offboard.position_source=odometry")  # fmt: skip
        f.wait_for("engaged")
        time.sleep(0.3)
        f.proc.send_signal(signal.SIGINT)
        out["sigint"] = f.result()
    finally:
        out["sitl_b"] = sitl.stop()


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Run both sequences once, side by side; every test below reads its part."""
    tmp = tmp_path_factory.mktemp("fly_sitl")
    out: dict[str, Any] = {"tmp": tmp}
    errors: list[BaseException] = []

    def run(seq: Any, sub: str) -> None:
        t0 = time.monotonic()
        try:
            d = tmp / sub
            d.mkdir()
            seq(d, out)
            print(f"sequence {sub}: {time.monotonic() - t0:.1f} s wall")
        except BaseException as exc:  # re-raised in the main thread below
            errors.append(exc)

    threads = [
        threading.Thread(target=run, args=a) for a in ((_sequence_a, "a"), (_sequence_b, "b"))
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join(240.0)
    if errors:
        raise errors[0]
    out["sitl"] = out["sitl_a"]
    out["sitl_analysis"] = _analyze(Path(out["sitl_a"][1]["ulog"]))
    return out


def test_the_law_meets_1_cm_steady_and_beats_the_stock_px4_baseline(flights) -> None:  # type: ignore[no-untyped-def]
    _, law = flights["law"]
    assert law["simulator"] and law["hover_thrust_source"] == "vehicle MPC_THR_HOVER"
    assert law["setpoint_rate_hz"] >= 50.0
    code, base = flights["baseline"]
    assert code == 0 and base["stop_reason"] == "duration", base
    ulog = Path(flights["sitl"][1]["ulog"])
    segs = flights["sitl_analysis"]["segments"]
    # OFFBOARD segments of stand-in A: [takeoff climb and the law (fly engages in OFFBOARD
    # after its own take-off), baseline, live, limit]; the climb and its settling take under
    # TAKEOFF_SIM_S of simulated time
    law_settle = TAKEOFF_SIM_S + SETTLE_SIM_S
    law_doc = _analyze(ulog, "--window", _sim_window(segs, 0, DROP_S - 0.05, law_settle))
    base_seg = [s for s in segs if s["mode"] == "OFFBOARD"][1]
    assert base_seg["t1_s"] - base_seg["t0_s"] > BASE_SETTLE_SIM_S + 1.0, base_seg
    base_doc = _analyze(ulog, "--window", _sim_window(segs, 1, None, BASE_SETTLE_SIM_S))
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
    assert changes["TRJ_K_F"]["accepted"] and changes["TRJ_K_F"]["new"] == pytest.approx(3.5)
    assert live["gains_at_stop"]["k_f"] == pytest.approx(3.5)
    assert live["gains_at_stop"]["alpha_f"] == pytest.approx(3.5)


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
    events = [e["text"] for e in flights["sitl_b"][1]["events"]]
    assert any("AUTO_LOITER" in t for t in events)


def test_position_stream_loss_stops_after_the_timeout_and_holds(flights) -> None:  # type: ignore[no-untyped-def]
    code, law = flights["law"]
    assert (code, law["stop_reason"]) == (13, "stream_lost"), law
    assert law["hold_confirmed"] is True and law["engaged_s"] > 5.0


def _sitl_events(flights: dict[str, Any], which: str) -> list[str]:
    return [e["text"] for e in flights[which][1]["events"]]


def test_nothing_arrives_at_the_vehicle_after_the_takeover_notice(flights) -> None:  # type: ignore[no-untyped-def]
    _, live = flights["live"]
    streams = flights["sitl_a"][1]["setpoint_streams"]
    t_send, notice = flights["takeover_sent_unix_s"], live["stop_unix_s"]
    during = [s for s in streams if s["link"] == "offboard" and s["first_unix_s"] <= t_send
              and s["last_unix_s"] >= t_send - 0.5]  # fmt: skip
    assert len(during) == 1 and during[0]["kind"] == "attitude", streams
    # the stand-in stamps a datagram when it reads it, at its next tick (1 ms of wall time at
    # 3x, tens of ms on a loaded machine): 50 ms covers a setpoint sent just before the notice
    assert during[0]["last_unix_s"] <= notice + 0.05
    later = [s for s in streams if notice + 0.05 < s["first_unix_s"] <= flights["live_exit_unix_s"]]
    assert later == []  # and no new stream until the process ended


def test_engage_failed_on_the_ground_and_when_the_setpoints_never_arrive(flights) -> None:  # type: ignore[no-untyped-def]
    code, grounded = flights["grounded"]
    assert (code, grounded["stop_reason"]) == (17, "engage_failed")
    assert "must be flying" in grounded["stop_detail"] and grounded["setpoints_sent"] == 0
    code, refused = flights["refused"]
    assert (code, refused["stop_reason"]) == (17, "engage_failed"), refused
    assert "OFFBOARD refused" in refused["stop_detail"] and refused["setpoints_sent"] > 50
    events = _sitl_events(flights, "sitl_b")
    refusal = "switching to OFFBOARD is currently not available: no offboard signal"
    assert any(t.startswith(refusal) for t in events), events
    assert any(t.startswith("failure injected: setpoint uplink off") for t in events)


def test_an_invalid_estimate_stops_and_holds(flights) -> None:  # type: ignore[no-untyped-def]
    assert flights["estimate_inject"] == 0
    code, est = flights["estimate"]
    assert (code, est["stop_reason"]) == (14, "estimate_invalid"), est
    assert est["hold_confirmed"] is True and est["engaged_s"] > 0.2


def test_wait_for_pilot_engages_when_the_gcs_selects_offboard(flights) -> None:  # type: ignore[no-untyped-def]
    assert flights["pilot_mode_result"] == 0
    code, pilot = flights["pilot"]
    assert (code, pilot["stop_reason"]) == (0, "duration"), pilot
    assert pilot["engaged_s"] >= 1.0 and pilot["hold_confirmed"] is True
    events = _sitl_events(flights, "sitl_b")
    to_offboard = [t for t in events if t.endswith("-> OFFBOARD (from offboard link)")]
    from_gcs = [t for t in events if t.endswith("-> OFFBOARD (from gcs link)")]
    # fly asked for OFFBOARD for the fence flight's take-off (it engaged from there), then to
    # engage the estimate and sigint flights (the refused one was denied); the pilot flight's
    # switch came from the ground station, and fly never asked for it
    assert len(from_gcs) == 1 and len(to_offboard) == 3, events
