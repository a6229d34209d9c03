"""Atomic writes: a write that fails midway leaves the old file whole and no temporary file."""

from __future__ import annotations

import stat
from pathlib import Path

import numpy as np
import pytest

from harness.core.atomic import write_atomic
from harness.core.trajectory import load_trajectory
from harness.core.workspace import analyse_workspace


class DiskFull(OSError):
    """Stands in for an error from the file system in the middle of a write."""


def test_a_write_that_raises_midway_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "table3.md"
    target.write_text("the old table\n", encoding="utf-8")
    seen = []

    def write(tmp: str) -> None:
        seen.append(Path(tmp))
        Path(tmp).write_text("half of the new ta", encoding="utf-8")
        # While it is written, the new content is elsewhere and the old file is whole.
        assert target.read_text(encoding="utf-8") == "the old table\n"
        raise DiskFull("no space left on device")

    with pytest.raises(DiskFull):
        write_atomic(target, write)
    assert target.read_text(encoding="utf-8") == "the old table\n"
    assert sorted(tmp_path.iterdir()) == [target]
    assert seen[0].parent == tmp_path and seen[0] != target


def test_a_failed_first_write_leaves_nothing(tmp_path: Path) -> None:
    target = tmp_path / "out" / "speed.md"

    def write(tmp: str) -> None:
        Path(tmp).write_bytes(b"x" * 1000)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_atomic(target, write)
    assert not target.exists()
    assert list(target.parent.iterdir()) == []


def test_a_finished_write_replaces_the_file_readable_by_all(tmp_path: Path) -> None:
    target = tmp_path / "t.txt"
    target.write_text("old", encoding="utf-8")
    write_atomic(target, lambda tmp: Path(tmp).write_text("new", encoding="utf-8"))
    assert target.read_text(encoding="utf-8") == "new"
    assert stat.S_IMODE(target.stat().st_mode) == 0o644
    assert sorted(tmp_path.iterdir()) == [target]


def _fail_on_array(monkeypatch, number: int) -> None:
    """Make numpy's .npy writer raise on the ``number``-th array, after a partial write."""
    real = np.lib.format.write_array
    calls = []

    def write_array(fh, array, *args, **kwargs) -> None:
        calls.append(1)
        if len(calls) == number:
            fh.write(b"\x93NUMPY partial")
            raise DiskFull("no space left on device")
        real(fh, array, *args, **kwargs)

    monkeypatch.setattr(np.lib.format, "write_array", write_array)


def test_a_trajectory_save_that_fails_midway_keeps_the_old_file(
    planned, tmp_path: Path, monkeypatch
) -> None:
    old = load_trajectory(planned["case2_bezier"])
    target = old.save(tmp_path / "t.npz")
    before = target.read_bytes()
    other = load_trajectory(planned["case2_nurbs"])
    _fail_on_array(monkeypatch, 4)  # format, format_version, time_s, then q_rad fails
    with pytest.raises(DiskFull):
        other.save(target)
    monkeypatch.undo()
    assert target.read_bytes() == before
    np.testing.assert_array_equal(load_trajectory(target).q_rad, old.q_rad)
    assert sorted(tmp_path.iterdir()) == [target]


def test_a_workspace_map_save_that_fails_midway_keeps_the_old_file(
    case2, tmp_path: Path, monkeypatch
) -> None:
    target = analyse_workspace(case2, resolution=5.0).save(tmp_path / "ws.npz")
    before = target.read_bytes()
    _fail_on_array(monkeypatch, 3)
    with pytest.raises(DiskFull):
        analyse_workspace(case2, resolution=2.5).save(target)
    monkeypatch.undo()
    assert target.read_bytes() == before
    assert sorted(tmp_path.iterdir()) == [target]
