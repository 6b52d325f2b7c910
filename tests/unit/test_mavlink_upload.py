"""The upload procedure on the in-memory fake vehicle: map, checks, safety, rollback."""

from __future__ import annotations

import dataclasses
import time
from collections import Counter

import pytest
from helpers.fake_link import FakeLink, FakeParam, FakeVehicle
from helpers.timing import scaled_s

from quadtune.commands.upload import restore, upload_config
from quadtune.core.errors import ConfigError, LinkTimeout, VehicleStateError
from quadtune.mavlink import paramfile
from quadtune.mavlink.parammap import DEFAULT_MAP, load_param_map, plan_from_config, resolve_field
from quadtune.mavlink.params import INT32, REAL32, decode, encode, same_value
from quadtune.mavlink.upload import UploadOptions
from quadtune.render.upload import upload_json

PMAP = load_param_map()
HEARTBEAT_S = 0.05  # the fake vehicle's heartbeat period: 20 times PX4's 1 Hz, to keep tests fast
CONFIG = """\
gains: {k_f: 2.5, k_z: 1.3}
trim: {torque_frd_nm: [0.001, -0.002, 0.0], hover_thrust: 0.42}
movement: {z_ref_m: 0.85, v_ref_m_s: 0.3, direction: cw}
"""


def fake_vehicle(**kw) -> FakeVehicle:
    params = {
        e.name: FakeParam(encode(0 if e.param_type == INT32 else 1.0, e.param_type), e.param_type)
        for e in PMAP
    }
    params["SYS_AUTOSTART"] = FakeParam(encode(4001, INT32), INT32)
    return FakeVehicle(params, **kw)


def values(v: FakeVehicle) -> dict[str, float | int]:
    return {n: decode(p.raw, p.param_type) for n, p in v.params.items()}


@pytest.fixture
def cfg(tmp_path):
    p = tmp_path / "scenario.yaml"
    p.write_text(CONFIG)
    return p


def run(cfg, v, **opts):
    link = FakeLink(v, heartbeat_period_s=HEARTBEAT_S)
    o = UploadOptions(timeout_s=scaled_s(0.3), retry_s=0.01, **opts)  # the fake answers at once
    return upload_config(cfg, "fake:", options=o, link_factory=lambda _url: link)


def test_default_map_has_the_documented_names_and_one_int32():
    names = [e.name for e in PMAP]
    assert names[:11] == [
        "TRJ_K_F", "TRJ_K_Z", "TRJ_A_F", "TRJ_A_Z", "TRJ_A_V", "TRJ_K_ROLL", "TRJ_K_PITCH",
        "TRJ_K_YAW", "TRJ_A_ROLL", "TRJ_A_PITCH", "TRJ_A_YAW",
    ]  # fmt: skip
    assert {"TRJ_TRIM_X", "TRJ_TRIM_Y", "TRJ_TRIM_Z", "TRJ_Z_REF", "TRJ_V_REF"} <= set(names)
    assert "MPC_THR_HOVER" in names
    assert [e.name for e in PMAP if e.param_type == INT32] == ["TRJ_DIR"]
    assert DEFAULT_MAP.name == "px4_params.yaml"


def test_map_rejects_long_names_and_bad_types(tmp_path):
    p = tmp_path / "m.yaml"
    p.write_text("params:\n  - {name: TRJ_NAME_TOO_LONG_X, field: gains.k_f, type: REAL32}\n")
    with pytest.raises(ConfigError, match=r"m\.yaml: params\[0\].*19 characters, expected 1..16"):
        load_param_map(p)
    p.write_text("params:\n  - {name: TRJ_K_F, field: gains.k_f, type: DOUBLE}\n")
    with pytest.raises(
        ConfigError, match=r"m\.yaml: params\[0\]\.type: expected one of .*'DOUBLE'"
    ):
        load_param_map(p)
    # the config's validator: unknown and missing keys, wrong types, duplicates, by key path
    head = "name: TRJ_K_F, field: gains.k_f"
    cases = {
        f"{{{head}, type: REAL32, maxi: 2}}": r"\.maxi: unknown key",
        "{name: TRJ_K_F, type: REAL32}": r"\.field: expected a value, found none",
        f"{{{head}, type: REAL32, min: low}}": r"\.min: expected a number, got 'low'",
        f"{{{head}, type: int32, values: {{a: b}}}}": r"\.values\.a: expected a number",
    }
    for item, want in cases.items():
        p.write_text(f"params:\n  - {item}\n")
        with pytest.raises(ConfigError, match=r"m\.yaml: params\[0\]" + want):
            load_param_map(p)
    p.write_text("params:\n" + "  - {name: TRJ_K_F, field: gains.k_f, type: REAL32}\n" * 2)
    with pytest.raises(ConfigError, match=r"m\.yaml: params\[1\]\.name: .*again"):
        load_param_map(p)


def test_resolve_field_walks_attributes_mappings_and_indices():
    @dataclasses.dataclass(frozen=True)
    class Trim:
        torque_frd_nm: tuple = (0.1, 0.2, 0.3)

    assert resolve_field({"trim": Trim()}, "trim.torque_frd_nm[2]") == 0.3
    with pytest.raises(ConfigError, match="no element \\[5\\]"):
        resolve_field({"trim": Trim()}, "trim.torque_frd_nm[5]")
    with pytest.raises(ConfigError, match="no field 'nope'"):
        resolve_field(Trim(), "nope")


def test_plan_maps_enum_skips_null_and_reports_every_bad_value():
    cfg = {
        "gains": dict.fromkeys(
            ["k_f", "k_z", "alpha_f", "alpha_z", "alpha_v", "k_roll", "k_pitch", "k_yaw",
             "alpha_roll", "alpha_pitch", "alpha_yaw"], 2.0),
        "trim": {"torque_frd_nm": (0.0, 0.0, 0.0), "hover_thrust": None},
        "movement": {"z_ref_m": 1.0, "v_ref_m_s": 0.3, "direction": "cw"},
    }  # fmt: skip
    planned, skipped = plan_from_config(cfg, PMAP)
    assert skipped == ["MPC_THR_HOVER: trim.hover_thrust is not set"]
    by = {p.name: p for p in planned}
    assert by["TRJ_DIR"].value == -1 and by["TRJ_DIR"].param_type == INT32
    bad = dict(cfg, gains=dict(cfg["gains"], k_f=float("nan"), k_z=1e9))
    with pytest.raises(ConfigError) as err:
        plan_from_config(bad, PMAP, where="x.yaml")
    msg = str(err.value)
    assert msg.startswith("x.yaml: ") and "\n" not in msg
    assert "gains.k_f (TRJ_K_F): expected a finite value, found nan" in msg
    assert "gains.k_z (TRJ_K_Z) = 1000000000.0: out of range, expected 0.01..50" in msg


def test_upload_writes_backs_up_and_verifies(cfg):
    v = fake_vehicle()
    v.params["TRJ_K_Z"] = FakeParam(encode(1.3, REAL32), REAL32)  # already what the config says
    before = values(v)
    res = run(cfg, v)
    assert res.error is None and res.verified and not res.rolled_back
    now = values(v)
    assert now["TRJ_K_F"] == 2.5 and now["TRJ_DIR"] == -1 and now["SYS_AUTOSTART"] == 4001
    assert decode(encode(0.42, REAL32), REAL32) == now["MPC_THR_HOVER"]
    backup = {e.name: e.value for e in paramfile.read(res.backup_path)}
    assert set(backup) == {e.name for e in PMAP}
    assert all(same_value(backup[n], before[n], v.params[n].param_type) for n in backup)
    assert res.backup_path.parent == cfg.parent
    assert set(res.written) == {c.name for c in res.changes if c.changed}
    assert "TRJ_K_Z" not in res.written and "TRJ_K_Z" in backup  # unchanged, still recorded
    assert v.sets_received == res.written  # nothing else was touched


def test_armed_vehicle_is_refused_before_anything_is_written(cfg):
    v = fake_vehicle(base_mode=128 | 1)
    with pytest.raises(VehicleStateError, match="armed.*--allow-armed"):
        run(cfg, v)
    assert v.sets_received == []
    assert list(cfg.parent.glob("*.params")) == []  # no backup either: nothing to record
    res = run(cfg, v, allow_armed=True)
    assert res.verified and res.armed


def test_missing_and_mistyped_names_are_listed_together(cfg):
    v = fake_vehicle()
    del v.params["TRJ_K_Z"], v.params["TRJ_A_YAW"]
    v.params["TRJ_V_REF"] = FakeParam(encode(1, INT32), INT32)
    with pytest.raises(VehicleStateError) as err:
        run(cfg, v)
    msg = str(err.value)
    assert "2 parameter(s) missing on the vehicle: TRJ_K_Z, TRJ_A_YAW" in msg
    assert "TRJ_V_REF is INT32 on the vehicle, the map says REAL32" in msg
    assert v.sets_received == []


class RefusesOne(FakeVehicle):
    """Never acknowledges (nor applies) writes of ``refuse``."""

    refuse = "TRJ_Z_REF"

    def handle(self, kind, system, component, **kw):
        if kind == "set" and kw["name"] == self.refuse:
            self.sets_received.append(kw["name"])
            return []
        return super().handle(kind, system, component, **kw)


def refusing_vehicle() -> RefusesOne:
    v = fake_vehicle()
    return RefusesOne(v.params)


def test_failure_partway_rolls_back_to_the_backup(cfg):
    v = refusing_vehicle()
    before = values(v)
    res = run(cfg, v)
    assert isinstance(res.error, LinkTimeout)
    assert res.rolled_back and not res.verified
    assert res.written == [n for n in res.written if n != "TRJ_Z_REF"] and res.written
    assert res.unconfirmed == ["TRJ_Z_REF"]
    msg = str(res.error)
    assert f"wrote {len(res.written)} of" in msg and "rolled back from the backup" in msg
    assert values(v) == before  # nothing lost


def test_no_rollback_leaves_the_writes_and_says_how_to_restore(cfg):
    v = refusing_vehicle()
    before = values(v)
    res = run(cfg, v, no_rollback=True)
    assert not res.rolled_back and res.written
    assert f"--restore {res.backup_path}" in str(res.error)
    assert values(v)["TRJ_K_F"] == 2.5
    link = FakeLink(v)
    back = restore(
        res.backup_path,
        "fake:",
        options=UploadOptions(timeout_s=scaled_s(0.3), retry_s=0.01),
        link_factory=lambda _u: link,
    )
    assert back.verified and values(v) == before
    assert back.backup_path.name.startswith(res.backup_path.stem + ".pre-restore-")


def test_dry_run_and_unchanged_values_write_nothing(cfg):
    v = fake_vehicle()
    res = run(cfg, v, dry_run=True)
    assert res.dry_run and res.to_write and v.sets_received == [] and res.backup_path is None
    run(cfg, v)
    v.sets_received.clear()
    again = run(cfg, v)
    assert again.to_write == [] and again.verified and v.sets_received == []


def test_declined_confirmation_writes_nothing(cfg):
    v = fake_vehicle()
    link = FakeLink(v)
    shown = []
    res = upload_config(
        cfg,
        "fake:",
        options=UploadOptions(timeout_s=scaled_s(0.3), retry_s=0.01),
        confirm=lambda changes: shown.append(changes) or False,
        link_factory=lambda _u: link,
    )
    assert shown and all(c.changed for c in shown[0])
    assert v.sets_received == [] and res.errors == [
        "cancelled at the confirmation prompt; nothing written"
    ]


def test_importing_the_upload_library_does_not_load_pymavlink():
    # pymavlink loads only when a real link opens, so `quadtune --help` stays fast.
    import subprocess
    import sys

    code = "import sys, quadtune.cli, quadtune.commands.upload; print('pymavlink' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_json_names_every_documented_field(cfg):
    res = run(cfg, fake_vehicle())
    j = upload_json(res)
    assert j["target"] == {"system": 1, "component": 1}
    assert {"name", "old", "new", "type"} <= set(j["changes"][0])
    assert j["backup_path"] == str(res.backup_path) and j["written"] == res.written
    assert j["verified"] is True and j["rolled_back"] is False and j["errors"] == []
    assert set(j["per_param_s"]) == set(res.written)


def test_custom_map_and_interrupt_mid_write_rolls_back(cfg, tmp_path):
    m = tmp_path / "mine.yaml"
    m.write_text(
        "params:\n"
        "  - {name: TRJ_K_F, field: gains.k_f, type: REAL32, min: 0, max: 10}\n"
        "  - {name: TRJ_K_Z, field: gains.k_z, type: REAL32, min: 0, max: 10}\n"
        "  - {name: SYS_AUTOSTART, field: gains.k_z, type: INT32, min: 0, max: 9}\n"
    )
    v = fake_vehicle()
    before = values(v)

    class CtrlC(FakeLink):
        def send_set(self, system, component, name, raw, param_type):
            super().send_set(system, component, name, raw, param_type)
            if name == "TRJ_K_Z" and raw != encode(1.0, REAL32):
                raise KeyboardInterrupt  # the user presses Ctrl-C while TRJ_K_Z is in flight

    link = CtrlC(v)
    with pytest.raises(ConfigError, match=r"SYS_AUTOSTART\): expected an integer, found 1.3"):
        upload_config(cfg, "fake:", map_path=m, link_factory=lambda _u: link)
    m.write_text("\n".join(m.read_text().splitlines()[:3]) + "\n")
    res = upload_config(
        cfg, "fake:", map_path=m, options=UploadOptions(timeout_s=scaled_s(0.3), retry_s=0.01),
        link_factory=lambda _u: link,
    )  # fmt: skip
    assert [c.name for c in res.changes] == ["TRJ_K_F", "TRJ_K_Z"]
    assert res.written == ["TRJ_K_F"] and res.unconfirmed == ["TRJ_K_Z"]
    assert res.rolled_back and "interrupted while writing" in str(res.error)
    assert values(v) == before


def confirming(v: FakeVehicle, then=None, **link_kw):
    """upload_config on a fresh FakeLink whose prompt runs ``then(link)`` and answers yes."""

    def say_yes(_changes):
        if then is not None:
            then(link)
        return True

    link = FakeLink(v, **{"heartbeat_period_s": HEARTBEAT_S, **link_kw})
    return lambda cfg, **opts: upload_config(
        cfg, "fake:", options=UploadOptions(timeout_s=scaled_s(0.3), retry_s=0.01, **opts),
        confirm=say_yes, link_factory=lambda _u: link,
    )  # fmt: skip


def test_vehicle_armed_during_the_prompt_is_caught_before_writing(cfg):
    # Someone arms while the user reads the diff, just before the answer: every heartbeat that
    # arrived before the prompt returned said disarmed. Only a heartbeat sent after the answer
    # tells; the old re-check (reading what was queued, without waiting) wrote to the armed
    # vehicle.
    v = fake_vehicle()

    def arm(_link):
        v.base_mode = 128 | 1

    with pytest.raises(VehicleStateError, match="armed while waiting for confirmation"):
        confirming(v, arm)(cfg)
    assert v.sets_received == [] and list(cfg.parent.glob("*.params")) == []


def test_armed_heartbeat_queued_during_a_long_prompt_is_seen_at_once(cfg):
    v = fake_vehicle()

    def arm_and_wait(_link):
        v.base_mode = 128
        time.sleep(3 * HEARTBEAT_S)  # heartbeats saying armed pile up while the prompt waits
        v.base_mode = 0  # and disarmed again: still refuse, the queue showed it armed

    with pytest.raises(VehicleStateError, match="armed while waiting"):
        confirming(v, arm_and_wait)(cfg)
    assert v.sets_received == []


def test_no_heartbeat_after_the_prompt_writes_nothing(cfg):
    v = fake_vehicle()

    def cut(_link):
        v.cut_after_sets = 0  # the vehicle goes silent while the prompt waits

    t0 = time.monotonic()
    with pytest.raises(LinkTimeout, match="no HEARTBEAT .* after the confirmation prompt"):
        confirming(v, cut)(cfg)
    assert v.sets_received == []
    assert time.monotonic() - t0 >= 1.5  # waited the whole heartbeat wait (HEARTBEAT_WAIT_MIN_S)


def test_vehicle_arming_during_the_write_stops_and_rolls_back(cfg):
    v = fake_vehicle()
    before = values(v)

    class ArmsAtThirdWrite(FakeVehicle):
        def handle(self, kind, system, component, **kw):
            if kind == "set" and len(self.sets_received) == 2:
                self.base_mode = 128
            return super().handle(kind, system, component, **kw)

    va = ArmsAtThirdWrite(v.params)
    # slow replies (a tenth of the heartbeat period) so that a heartbeat falls inside the write
    res = confirming(va, latency_s=HEARTBEAT_S / 10)(cfg)
    assert isinstance(res.error, VehicleStateError) and "armed during the write" in str(res.error)
    assert res.rolled_back and not res.verified and "rolled back from the backup" in str(res.error)
    assert 2 <= len(res.written) < len(res.to_write)
    assert values(va) == before
    va.base_mode = 0
    ok = confirming(va, latency_s=HEARTBEAT_S / 10)(cfg, allow_armed=True)
    assert ok.verified  # --allow-armed: the same upload goes through


def test_fake_link_timing_matches_the_real_link():
    """recv(t) waits up to t in wall time; recv(0.0) returns what has arrived, at once.

    Only what load cannot break is checked: recv(0.0) gives None when nothing is due (it never
    waits for the next heartbeat), recv(t) returns nothing before it waited t or a heartbeat
    came, and a heartbeat is never early.
    """
    link = FakeLink(fake_vehicle(), heartbeat_period_s=1.0, latency_s=0.0)
    t_start = time.monotonic()
    assert link.recv(0.0) is not None  # the first heartbeat has arrived
    assert None in [link.recv(0.0) for _ in range(3)]  # the next is due 1 s after the first
    t0 = time.monotonic()
    msg = link.recv(0.3)
    assert msg is not None or time.monotonic() - t0 >= 0.29
    assert msg is None or time.monotonic() - t_start >= 0.95
    hb = link.recv(scaled_s(2.0)) if msg is None else msg
    assert hb is not None and time.monotonic() - t_start >= 0.95


def test_only_the_planned_names_are_read_unless_everything_is_backed_up(cfg):
    v = fake_vehicle()
    link = FakeLink(v, heartbeat_period_s=HEARTBEAT_S)
    o = UploadOptions(timeout_s=scaled_s(0.3), retry_s=0.01)
    res = upload_config(cfg, "fake:", options=o, link_factory=lambda _u: link)
    kinds = [k for k, _ in link.sent if k != "heartbeat"]
    assert res.verified and "list" not in kinds
    # Each planned name is read before writing and again to verify; a reply later than
    # retry_s (a starved machine) repeats a read, of a planned name only.
    reads = Counter(str(kw["name"]) for k, kw in link.sent if k == "read")
    assert set(reads) == {e.name for e in PMAP}
    assert all(n >= 2 for n in reads.values()), reads
    cfg.write_text(CONFIG.replace("k_f: 2.5", "k_f: 2.75"))
    link = FakeLink(v, heartbeat_period_s=HEARTBEAT_S)
    o = UploadOptions(timeout_s=scaled_s(0.3), retry_s=0.01, backup_all=True)
    res = upload_config(cfg, "fake:", options=o, link_factory=lambda _u: link)
    assert res.verified and ("list", {"system": 1, "component": 1}) in link.sent
    assert {e.name for e in paramfile.read(res.backup_path)} == set(v.params)  # SYS_AUTOSTART too


def test_a_restore_that_fails_after_its_first_write_is_rolled_back(cfg, tmp_path):
    v = refusing_vehicle()  # never takes TRJ_Z_REF
    before = values(v)
    plan = tmp_path / "other.params"
    plan.write_text("1\t1\tTRJ_K_F\t3.5\t9\n1\t1\tTRJ_Z_REF\t0.7\t9\n1\t1\tTRJ_DIR\t1\t6\n")
    link = FakeLink(v, heartbeat_period_s=HEARTBEAT_S)
    res = restore(plan, "fake:", options=UploadOptions(timeout_s=scaled_s(0.3), retry_s=0.01),
                  link_factory=lambda _u: link)  # fmt: skip
    assert isinstance(res.error, LinkTimeout) and res.written == ["TRJ_K_F"]
    assert res.rolled_back and values(v) == before
