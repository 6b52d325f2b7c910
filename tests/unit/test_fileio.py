"""Atomic writes: all or nothing, and the mode open() would give."""

from __future__ import annotations

import errno
import io
import os
from pathlib import Path

import pytest

from quadtune.core.errors import ConfigError, OutputError
from quadtune.fileio import (
    atomic_open,
    atomic_write_text,
    check_writable,
    default_mode,
    make_out_dir,
    probe_directory,
)


def test_a_failed_write_leaves_the_old_file_and_no_temp(tmp_path) -> None:
    target = tmp_path / "metrics.json"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_open(target) as fh:
        fh.write(b"half of the new")
        raise RuntimeError("crash mid-write")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]


def test_new_files_get_the_umask_mode_or_the_one_asked_for(tmp_path) -> None:
    atomic_write_text(tmp_path / "a.txt", "x")
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == default_mode()
    atomic_write_text(tmp_path / "b.txt", "x", mode=0o640)
    assert (tmp_path / "b.txt").stat().st_mode & 0o777 == 0o640
    assert default_mode() == 0o666 & ~_umask()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_make_out_dir_creates_parents_and_names_the_option(tmp_path) -> None:
    from quadtune.core.errors import ConfigError
    from quadtune.fileio import make_out_dir

    make_out_dir(tmp_path / "a" / "b", "--out", ConfigError)
    assert (tmp_path / "a" / "b").is_dir()
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ConfigError, match=r"^--out .*file: exists and is not a directory$"):
        make_out_dir(blocker, "--out", ConfigError)
    with pytest.raises(ConfigError, match=r"^--out .*file/x: cannot create the directory"):
        make_out_dir(blocker / "x", "--out", ConfigError)


# --- output-path errors: one line naming the path and the reason, nothing half-written ------


class _FullDisk(io.RawIOBase):
    """A file whose second write finds the disk full (ENOSPC), as a real one mid-write would."""

    def __init__(self, real) -> None:
        self.real, self.writes = real, 0

    def writable(self) -> bool:
        return True

    def write(self, b) -> int:
        self.writes += 1
        if self.writes > 1:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return self.real.write(b)

    def fileno(self) -> int:
        return self.real.fileno()

    def close(self) -> None:
        self.real.close()
        super().close()


def test_a_full_disk_mid_write_is_one_error_and_leaves_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "metrics.json"
    target.write_text("old")
    real_fdopen = os.fdopen
    monkeypatch.setattr(os, "fdopen", lambda fd, mode: _FullDisk(real_fdopen(fd, mode)))
    with pytest.raises(OutputError) as exc, atomic_open(target) as fh:
        fh.write(b"first part")
        fh.write(b"second part")
    assert str(exc.value) == f"{target}: cannot write the output (No space left on device)"
    assert exc.value.exit_code == 2
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]


@pytest.mark.parametrize(
    ("where", "err"),
    [("replace", errno.EROFS), ("mkstemp", errno.EACCES), ("fsync", errno.EIO)],
)
def test_each_step_of_a_write_that_fails_is_one_error(tmp_path, monkeypatch, where, err):
    import tempfile

    def fail(*_a, **_k):
        raise OSError(err, os.strerror(err))

    owner = tempfile if where == "mkstemp" else os
    monkeypatch.setattr(owner, where, fail)
    target = tmp_path / "a.txt"
    with pytest.raises(OutputError) as exc:
        atomic_write_text(target, "x")
    assert str(exc.value) == f"{target}: cannot write the output ({os.strerror(err)})"
    assert list(tmp_path.iterdir()) == []


def test_pseudo_file_systems_fail_the_checks_before_any_work(tmp_path) -> None:
    """Root passes ``os.access`` on /proc; the probe (a temp file made and removed) does not."""
    with pytest.raises(ConfigError, match=r"^/proc/nope: cannot write the --out directory \("):
        check_writable("/proc/nope", "--out directory", ConfigError, directory=True)
    with pytest.raises(ConfigError, match=r"^--out /proc/nope: cannot create the directory"):
        make_out_dir(Path("/proc/nope"), "--out", ConfigError)
    assert probe_directory(tmp_path) is None and list(tmp_path.iterdir()) == []


def test_cli_output_on_proc_is_one_line_exit_2(tmp_path, synthetic_flight) -> None:
    from typer.testing import CliRunner

    from quadtune.cli import app

    log = synthetic_flight()
    for argv in (
        ["analyze", str(log), "--out", "/proc/nope"],
        ["analyze", str(log), "--html", "/proc/nope.html"],
        ["simulate", "thesis_circle", "--out", "/proc/nope", "--no-plots"],
    ):
        res = CliRunner().invoke(app, argv)
        assert res.exit_code == 2, res.output
        lines = res.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: /proc/nope"), lines
        assert "Traceback" not in res.output and "Errno" not in res.stderr


def test_a_path_error_no_check_caught_is_one_line(tmp_path, monkeypatch) -> None:
    """An OSError naming a path that escapes a command (a file system failing mid-run)."""
    from typer.testing import CliRunner

    from quadtune import sim_output
    from quadtune.cli import app

    def full(*_a, **_k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp_path / "o" / "x.ulg"))

    monkeypatch.setattr(sim_output, "atomic_write_text", full)
    out = tmp_path / "o"
    res = CliRunner().invoke(app, ["simulate", "thesis_circle", "--out", str(out), "--no-plots"])
    assert res.exit_code == 2, res.output
    assert res.stderr.splitlines() == [
        f"error: {tmp_path / 'o' / 'x.ulg'}: no space left on device"
    ], res.stderr
