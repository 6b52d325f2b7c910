"""``trim --write`` against awkward files: aliases, symlinks, permissions, line endings."""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

import pytest
from helpers.other_user import run_as_nobody, skip_unless_nobody_can_run
from typer.testing import CliRunner

from quadtune.cli import app
from quadtune.config import load_config
from quadtune.configedit import write_trim
from quadtune.core.errors import ConfigError

ALIASED = """\
initial:
  vel_ned_m_s: &zero [0.0, 0.0, 0.0]
trim:
  torque_frd_nm: *zero
"""


def test_an_aliased_key_gets_its_own_value_and_the_anchor_is_untouched(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(ALIASED)
    write_trim(cfg, (0.01, -0.02, 0.003), 0.45)
    s = load_config(cfg)
    assert s.initial.vel_ned_m_s == (0.0, 0.0, 0.0)
    assert s.trim.torque_frd_nm == (0.01, -0.02, 0.003)
    assert "&zero [0.0, 0.0, 0.0]" in cfg.read_text()


def test_an_anchored_trim_section_is_refused(tmp_path):
    cfg = tmp_path / "c.yaml"
    text = "trim: &t {hover_thrust: 0.5}\n"
    cfg.write_text(text)
    with pytest.raises(ConfigError, match=r"trim: is anchored \(&t\)"):
        write_trim(cfg, (0.0, 0.0, 0.0), 0.4)
    assert cfg.read_text() == text


def test_a_symlinked_config_is_written_through_to_its_target(tmp_path):
    real = tmp_path / "real" / "quad.yaml"
    real.parent.mkdir()
    real.write_text("trim: {hover_thrust: 0.5}\n")
    link = tmp_path / "quad.yaml"
    link.symlink_to(real)
    summary = write_trim(link, (0.0, 0.001, 0.0), 0.41)
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert load_config(real).trim.hover_thrust == 0.41
    assert summary.target == real and summary.backup_path.parent == real.parent


def test_a_read_only_config_is_refused_unless_forced(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("trim: {hover_thrust: 0.5}\n")
    cfg.chmod(0o444)
    with pytest.raises(ConfigError, match=r"read-only \(mode 0444\).*--force"):
        write_trim(cfg, None, 0.41)
    assert load_config(cfg).trim.hover_thrust == 0.5
    write_trim(cfg, None, 0.41, force=True)
    assert load_config(cfg).trim.hover_thrust == 0.41
    assert stat.S_IMODE(cfg.stat().st_mode) == 0o444  # the mode is kept


def test_crlf_line_endings_are_kept(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_bytes(b"# dos file\r\nvehicle:\r\n  mass_kg: 1.1\r\ntrim:\r\n  hover_thrust: 0.5\r\n")
    write_trim(cfg, (0.0, 0.002, 0.0), 0.42)
    data = cfg.read_bytes()
    assert data.count(b"\r\n") == data.count(b"\n") >= 5
    assert data.startswith(b"# dos file\r\n")
    assert load_config(cfg).trim.hover_thrust == 0.42


def test_cli_refuses_a_read_only_config_before_reading_the_log(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("{}\n")
    cfg.chmod(0o444)
    res = CliRunner().invoke(app, ["trim", str(tmp_path / "missing.ulg"), "--write", str(cfg)])
    assert res.exit_code == 2
    assert res.stderr.strip().splitlines() == [
        f"error: {cfg}: the config is read-only (mode 0444); make it writable or pass --force"
    ]


def test_read_only_directory_is_one_error_line_without_roots_override(trim_hover_log):
    """As user 65534 (root would override the permissions): one error line, nothing changed."""
    skip_unless_nobody_can_run()
    log = trim_hover_log()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        cfg = folder / "c.yaml"
        cfg.write_text("{}\n")
        (folder / "hover.ulg").write_bytes(log.read_bytes())
        cfg.chmod(0o666)  # the file is writable; its directory is not
        folder.chmod(0o555)
        try:
            argv = ["trim", str(folder / "hover.ulg"), "--write", str(cfg), "--method", "B"]
            res = run_as_nobody(argv, cwd="/")
        finally:
            folder.chmod(0o755)
        assert res.returncode == 2, res.stderr
        assert res.stderr.strip().splitlines()[-1] == (
            f"error: {cfg}: cannot write in {folder} (no write permission for the new file and"
            " its backup); nothing was changed"
        )
        assert "Traceback" not in res.stderr
        assert cfg.read_text() == "{}\n" and sorted(p.name for p in folder.iterdir()) == [
            "c.yaml",
            "hover.ulg",
        ]
