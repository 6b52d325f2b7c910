"""The live parameters alone: the served table, PARAM_SETs checked against the map's ranges,
and accepted changes applied to the scenario and the law at once."""

from __future__ import annotations

from pathlib import Path

import pytest

from quadtune.config import load_config
from quadtune.core.offboard import OffboardLaw
from quadtune.core.trajectory import build_curve
from quadtune.mavlink import offboard as ob
from quadtune.mavlink.param_server import SetRequest
from quadtune.mavlink.params import INT32, REAL32, encode
from quadtune.offboard.param_service import ParamService

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "thesis_circle.yaml"


def _set(svc: ParamService, name: str, value: float, ptype: int = REAL32) -> None:
    req = SetRequest(1, ob.MAV_COMP_ID_ONBOARD_COMPUTER, name, encode(value, ptype), ptype)
    svc.server.handle(req, 0.0)


def _service() -> tuple[ParamService, list[tuple[str, int]]]:
    events: list[tuple[str, int]] = []
    return ParamService(lambda: 1.5, lambda text, level: events.append((text, level))), events


def test_the_served_table_holds_the_scenario_s_values() -> None:
    s = load_config(CONFIG)
    svc, _ = _service()
    served = svc.serve(s, 1)
    assert served["TRJ_K_F"] == pytest.approx(s.gains.k_f)
    assert svc.server.get("TRJ_A_F") == pytest.approx(s.gains.alpha_f)
    assert svc.pending == [] and svc.changes == []


def test_changes_queue_until_applied_then_reach_the_scenario_and_the_law() -> None:
    s = load_config(CONFIG)
    p0 = s.initial.pos_ned_m
    law = OffboardLaw(s, build_curve(s.trajectory, (p0[0], p0[1])), 0.5)
    svc, events = _service()
    svc.serve(s, 1)
    _set(svc, "TRJ_K_F", 3.5)
    _set(svc, "TRJ_A_F", 500.0)  # the map's maximum is 50
    _set(svc, "TRJ_DIR", -1, INT32)
    assert [(c.name, c.accepted) for c in svc.pending] == [
        ("TRJ_K_F", True),
        ("TRJ_A_F", False),
        ("TRJ_DIR", True),
    ]
    s2 = svc.apply(s, law)
    assert svc.pending == [] and len(svc.changes) == 3 and svc.changes[0].t_s == 1.5
    assert s2.gains.k_f == pytest.approx(3.5) and s2.movement.direction == "cw"
    assert law.position.gains.k_f == pytest.approx(3.5)
    assert law.position.movement.direction == "cw"
    assert law.position.gains.alpha_f == pytest.approx(s.gains.alpha_f)
    assert "above the maximum" in svc.changes[1].reason
    assert [level for _t, level in events] == [6, 4, 6]
    assert svc.server.get("TRJ_A_F") == pytest.approx(s.gains.alpha_f)


def test_changes_before_the_law_exists_still_reach_the_scenario() -> None:
    s = load_config(CONFIG)
    svc, _ = _service()
    svc.serve(s, 1)
    _set(svc, "TRJ_K_F", 3.5)
    assert svc.apply(s, None).gains.k_f == pytest.approx(3.5)
