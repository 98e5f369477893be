"""Atomic outputs: complete or absent, never partial."""

import os
import stat

import pytest
from killed_write import kill_inside_a_write

from ikrl.io import atomic_output, remove_partial_files


def test_output_appears_only_on_success(tmp_path):
    out = tmp_path / "sub" / "table.csv"
    with atomic_output(out) as tmp:
        tmp.write_text("a,b\n1,2\n")
        assert not out.exists()  # nothing visible while the job writes
    assert out.read_text() == "a,b\n1,2\n"
    assert list(out.parent.iterdir()) == [out]


def test_failure_leaves_old_file_and_no_partial(tmp_path):
    out = tmp_path / "table.csv"
    out.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_output(out) as tmp:
            tmp.write_text("half a tab")
            raise RuntimeError("job died")
    assert out.read_text() == "old"
    assert list(tmp_path.iterdir()) == [out]


def test_permissions_follow_umask(tmp_path):
    previous = os.umask(0o022)
    try:
        with atomic_output(tmp_path / "x.csv") as tmp:
            tmp.write_text("x")
    finally:
        os.umask(previous)
    assert stat.S_IMODE((tmp_path / "x.csv").stat().st_mode) == 0o644


def test_the_temporary_files_of_killed_writes_are_removed_and_nothing_else(tmp_path):
    """What a SIGKILL inside atomic_output leaves (it cannot clean up) is what remove_partial_files deletes."""
    left = [kill_inside_a_write(tmp_path / name) for name in ("resume.pt", "history.csv")]
    stale = sorted(tmp_path.glob(".*.partial*"))
    assert stale == sorted(left) and not (tmp_path / "resume.pt").exists()
    kept = [tmp_path / "policy.pt", tmp_path / "notes.partial.txt", tmp_path / ".hidden"]
    for path in kept:
        path.write_text("complete")
    assert remove_partial_files(tmp_path) == stale
    assert sorted(tmp_path.iterdir()) == sorted(kept)
    assert remove_partial_files(tmp_path / "missing") == []
