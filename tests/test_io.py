"""Atomic outputs: complete or absent, never partial."""

import os
import stat

import pytest

from ikrl.io import atomic_output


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
