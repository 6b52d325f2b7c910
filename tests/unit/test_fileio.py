"""Atomic writes: all or nothing, and the mode open() would give."""

from __future__ import annotations

import os

import pytest

from quadtune.fileio import atomic_open, atomic_write_text, default_mode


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
