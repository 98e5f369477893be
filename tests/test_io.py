"""Atomic outputs: complete or absent, never partial."""

import errno
import os
import stat
from pathlib import Path

import pytest
from killed_write import kill_inside_a_write

from ikrl.io import OutputWriteError, atomic_output, remove_partial_files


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


def test_a_write_that_fails_names_the_file_and_leaves_nothing(tmp_path):
    out = tmp_path / "policy.pt"
    with pytest.raises(OutputWriteError, match=f"cannot write {out}: No space left on device"):
        with atomic_output(out) as tmp:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("population", [False, True], ids=["one-seed", "population"])
def test_a_training_job_whose_policy_cannot_be_written_leaves_none_of_its_outputs(tmp_path, monkeypatch, capsys,
                                                                                 population):  # fmt: skip
    """A full disk when the last seed's policy is saved: one line naming the file, exit 2, and no seed's history or
    policy left (the histories were written first, and would have looked complete)."""
    import torch

    from ikrl import cli

    seeds = ["0", "1"] if population else ["0"]
    last_policy = tmp_path / f"s{seeds[-1]}" / "policy.pt"
    save = torch.save

    def disk_full(obj, file, *args, **kwargs):
        path = Path(getattr(file, "name", file))  # a path, or the handle a checkpoint is written through
        if path.name.startswith(".policy.pt.") and path.parent == last_policy.parent:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return save(obj, file, *args, **kwargs)

    monkeypatch.setattr(torch, "save", disk_full)
    seed_flags = ["--seeds", *seeds] if population else ["--seed", "0"]
    code = cli.main(["train-sac", "--variant", "baseline", "--n-joints", "2", *seed_flags, "--hyperparameters",
                     '{"n_episodes": 2, "start_buffer_size": 10}', "--n-time-steps", "20",
                     "--history", str(tmp_path / "s{seed}" / "history.csv"),
                     "--out", str(tmp_path / "s{seed}" / "policy.pt")])  # fmt: skip
    error = capsys.readouterr().err
    assert code == 2 and error.count("\n") == 1 and "Traceback" not in error
    assert f"cannot write {last_policy}: No space left on device" in error
    left = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    assert not [p for p in left if p.name in ("history.csv", "policy.pt") or ".partial" in p.name], left
