"""Storing trim values in a config: comments kept, backup first, atomic, validated."""

from __future__ import annotations

import os

import pytest

from quadtune import fileio
from quadtune.config import load_config
from quadtune.configedit import write_trim
from quadtune.core.errors import ConfigError
from quadtune.render.trim import written_lines as format_summary

CONFIG = """\
# Hover scenario (header comment)
vehicle:
  mass_kg: 1.2        # weighed with the battery
  inertia_kg_m2: [0.012, 0.012, 0.022]

trim:
  # offsets from the last hover
  torque_frd_nm: [0.0, 0.001, 0.0]   # FRD, N m
  hover_thrust: 0.5

simulation: {duration_s: 20.0, seed: 3}
"""


def _lines_outside_trim(text: str) -> list[str]:
    lines = text.splitlines()
    return [ln for ln in lines if "torque_frd_nm" not in ln and "hover_thrust" not in ln]


def test_values_written_comments_and_the_rest_kept(tmp_path):
    cfg = tmp_path / "hover.yaml"
    cfg.write_text(CONFIG)
    summary = write_trim(cfg, (0.0123456789, -0.049, 1e-9), 0.40853)
    text = cfg.read_text()
    assert _lines_outside_trim(text) == _lines_outside_trim(CONFIG)  # byte for byte
    assert "# FRD, N m" in text and "# offsets from the last hover" in text
    s = load_config(cfg)
    assert s.trim.torque_frd_nm == (0.012346, -0.049, 0.0)  # rounded to 1e-6 N m
    assert s.trim.hover_thrust == 0.4085  # rounded to 1e-4
    assert s.vehicle.mass_kg == 1.2
    assert summary.backup_path.read_text() == CONFIG
    changes = {c.key: (c.old, c.new) for c in summary.changes}
    assert changes["torque_frd_nm"] == ([0.0, 0.001, 0.0], [0.012346, -0.049, 0.0])
    assert changes["hover_thrust"] == (0.5, 0.4085)
    lines = format_summary(summary)
    assert any("trim.hover_thrust: 0.5 -> 0.4085" in ln for ln in lines)
    assert any(str(summary.backup_path) in ln for ln in lines)


def test_missing_trim_section_is_added_and_hover_none_keeps_the_old(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("# only a vehicle\nvehicle:\n  mass_kg: 1.0\n")
    write_trim(cfg, (0.0, 0.049, 0.0), None)
    s = load_config(cfg)
    assert s.trim.torque_frd_nm == (0.0, 0.049, 0.0) and s.trim.hover_thrust is None
    assert cfg.read_text().startswith("# only a vehicle\nvehicle:\n  mass_kg: 1.0\n")


def test_each_write_keeps_its_own_backup(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(CONFIG)
    first = write_trim(cfg, (0.0, 0.01, 0.0), None).backup_path
    second = write_trim(cfg, (0.0, 0.02, 0.0), None).backup_path
    assert first != second
    assert first.read_text() == CONFIG
    assert "0.01" in second.read_text()


def test_a_crash_before_the_replace_leaves_the_old_config_and_no_temp(tmp_path, monkeypatch):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(CONFIG)
    real_replace = os.replace

    def crash(src, dst):
        if os.fspath(dst) == os.fspath(cfg):
            raise OSError(28, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(fileio.os, "replace", crash)
    with pytest.raises(ConfigError, match="No space left on device.*config is unchanged"):
        write_trim(cfg, (0.0, 0.05, 0.0), 0.41)
    assert cfg.read_text() == CONFIG
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left[0] == "c.yaml" and all(n.endswith(".bak") for n in left[1:])  # backup, no temp
    assert not any(n.endswith(".tmp") for n in left)


def test_values_the_loader_rejects_are_never_written(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(CONFIG)
    with pytest.raises(ConfigError, match=r"hover_thrust.*left unchanged"):
        write_trim(cfg, (0.0, 0.0, 0.0), 1.3)  # MPC_THR_HOVER is a fraction < 1
    assert cfg.read_text() == CONFIG
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml"]  # no backup, no temp


def test_unreadable_configs_are_refused_with_the_file_named(tmp_path):
    with pytest.raises(ConfigError, match="missing.yaml: config file not found"):
        write_trim(tmp_path / "missing.yaml", (0.0, 0.0, 0.0), None)
    bad = tmp_path / "bad.yaml"
    bad.write_text("trim: [1, 2\n")
    with pytest.raises(ConfigError, match="bad.yaml: YAML syntax error"):
        write_trim(bad, (0.0, 0.0, 0.0), None)
    seq = tmp_path / "seq.yaml"
    seq.write_text("trim: 3\n")
    with pytest.raises(ConfigError, match="trim: expected a mapping"):
        write_trim(seq, (0.0, 0.0, 0.0), None)


def test_tiny_values_are_written_so_that_the_loader_reads_numbers(tmp_path):
    # ruamel would write 1e-06, which YAML 1.1 readers (PyYAML) read as a string; the writer
    # uses fixed-point text instead, a number to every YAML reader
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "trim:\n  torque_frd_nm: [0.0, 0.0, 0.0]\n"
        "vehicle: {inertia_kg_m2: [1.1e-2, 1.1e-2, 2.1e-2]}\n"
    )
    write_trim(cfg, (1e-6, -3e-6, 2e-5), None)
    text = cfg.read_text()
    assert "[0.000001, -0.000003, 0.00002]" in text
    assert "[1.1e-2, 1.1e-2, 2.1e-2]" in text  # values read from the file keep their own spelling
    assert load_config(cfg).trim.torque_frd_nm == (1e-6, -3e-6, 2e-5)


def test_a_config_that_does_not_load_is_not_touched(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("vehicel: {mass_kg: 1.0}\n")
    with pytest.raises(ConfigError, match=r"c.yaml: vehicel: unknown key.*fix the config first"):
        write_trim(cfg, (0.0, 0.0, 0.0), None)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml"]


def test_config_and_backup_keep_the_config_permissions(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(CONFIG)
    cfg.chmod(0o640)
    summary = write_trim(cfg, (0.0, 0.01, 0.0), None)
    assert cfg.stat().st_mode & 0o777 == 0o640
    assert summary.backup_path.stat().st_mode & 0o777 == 0o640
