"""Atomic outputs: complete or absent, never partial."""

import errno
import os
import stat
from pathlib import Path

import pytest
from killed_write import kill_inside_a_write

from ikrl.io import OutputWriteError, all_or_nothing, atomic_output, remove_partial_files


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


# ------------------------------------------------------------- staged blocks: a job's files appear together


def test_a_staged_block_shows_its_files_only_when_all_are_written(tmp_path):
    outs = [tmp_path / "a.csv", tmp_path / "sub" / "b.csv"]
    with all_or_nothing(outs, staged=True):
        for out in outs:
            with atomic_output(out) as tmp:
                tmp.write_text(out.name)
            assert not out.exists()  # complete, but not yet in place
        with atomic_output(tmp_path / "other.csv") as tmp:  # not one of the block's: in place at once
            tmp.write_text("x")
        assert (tmp_path / "other.csv").exists()
    assert [out.read_text() for out in outs] == ["a.csv", "b.csv"]
    assert not list(tmp_path.rglob(".*.partial*"))


def test_a_staged_block_that_fails_leaves_none_of_its_files(tmp_path):
    outs = [tmp_path / "a.csv", tmp_path / "b.csv"]
    outs[1].write_text("an earlier run's")  # an old output goes too: it belongs to no complete run now
    with pytest.raises(OutputWriteError, match=f"cannot write {outs[1]}: No space left on device"):
        with all_or_nothing(outs, staged=True):
            with atomic_output(outs[0]) as tmp:
                tmp.write_text("complete")
            with atomic_output(outs[1]) as tmp:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp))
    assert list(tmp_path.iterdir()) == []


def test_an_unwritable_place_is_named_as_a_failed_write(tmp_path):
    blocker = tmp_path / "figures"
    blocker.write_text("a file where the folder belongs")
    with pytest.raises(OutputWriteError, match=f"cannot write {blocker / 'a.png'}: "):
        with atomic_output(blocker / "a.png") as tmp:
            tmp.write_text("x")


def _trajectory_specs(tmp_path, count: int = 3) -> list[dict]:
    """Cheap figures (Fig. 3.11 at N = 2: CCD computed in the job) for batches."""
    return [
        {"kind": "ccd-trajectory", "n_joints": 2, "out": str(tmp_path / "figs" / f"f{i}.png")} for i in range(count)
    ]


def _disk_full_at_the_second_figure(monkeypatch):
    """Every figure's save fails at the second call as on a full disk (ENOSPC); returns the real savefig."""
    import matplotlib.figure

    savefig, calls = matplotlib.figure.Figure.savefig, []

    def disk_full_at_the_second(self, fname, *args, **kwargs):
        calls.append(fname)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(fname))
        return savefig(self, fname, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", disk_full_at_the_second)
    return savefig


def test_a_figure_batch_whose_second_write_fails_leaves_none_of_its_figures(tmp_path, monkeypatch):
    """A full disk at the second of three PNGs: one line naming that figure and the cause, no PNG (not the
    first, complete one) and no temporary file left; the same batch then draws all three."""
    import matplotlib.figure

    from ikrl import figure_specs

    specs = _trajectory_specs(tmp_path)
    savefig = _disk_full_at_the_second_figure(monkeypatch)
    with pytest.raises(ValueError) as refused:
        figure_specs.draw_batch(specs)
    message = str(refused.value)
    assert (
        message
        == f"figure ccd-trajectory -> {specs[1]['out']}: cannot write {specs[1]['out']}: No space left on device"
    )
    assert list((tmp_path / "figs").iterdir()) == []
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    assert figure_specs.draw_batch(specs) == [Path(spec["out"]) for spec in specs]
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == ["f0.png", "f1.png", "f2.png"]


def test_a_figure_batch_with_a_bad_input_after_good_figures_leaves_none(tmp_path):
    from ikrl import figure_specs

    cut = tmp_path / "cut.csv"
    cut.write_text("variant,n_joints,seed,episode,alpha_loss,alpha\nbaseline,2,0,1,0.5,0.2\nbaseline,2,0,2,0.")
    specs = [*_trajectory_specs(tmp_path, 2),
             {"kind": "alpha-loss", "histories": [str(cut)], "title": "t", "out": str(tmp_path / "figs" / "a.png")}]  # fmt: skip
    with pytest.raises(ValueError, match=rf"^figure alpha-loss -> {specs[2]['out']}: training history {cut} is "):
        figure_specs.draw_batch(specs)
    assert list((tmp_path / "figs").iterdir()) == []
    with pytest.raises(ValueError, match="figure ccd-trajectory writes it too"):
        figure_specs.draw_batch([*specs[:2], {**specs[0], "n_joints": 3}])


_KILLED_BATCH = (
    "import json, os, signal, sys\n"
    "import matplotlib.figure\n"
    "from ikrl import figure_specs\n"
    "savefig, calls = matplotlib.figure.Figure.savefig, []\n"
    "def killed_at_the_third(self, *args, **kwargs):\n"
    "    calls.append(1)\n"
    "    if len(calls) == 3:\n"
    "        os.kill(os.getpid(), signal.SIGKILL)\n"
    "    return savefig(self, *args, **kwargs)\n"
    "matplotlib.figure.Figure.savefig = killed_at_the_third\n"
    "figure_specs.draw_batch(json.loads(sys.argv[1]))\n"
)


def test_a_figure_batch_killed_midway_leaves_no_figure_under_its_name(tmp_path):
    """SIGKILL while the third of three PNGs is drawn: the two drawn before are complete but stay under their
    temporary names, which the next attempt's clean-up (remove_partial_files) deletes."""
    import json
    import signal
    import subprocess
    import sys

    specs = _trajectory_specs(tmp_path)
    killed = subprocess.run([sys.executable, "-c", _KILLED_BATCH, json.dumps(specs)], capture_output=True)
    assert killed.returncode == -signal.SIGKILL, killed.stderr.decode()[-2000:]
    figures = tmp_path / "figs"
    assert not [spec["out"] for spec in specs if Path(spec["out"]).exists()], (
        "a killed batch left complete-looking PNGs"
    )
    assert len(remove_partial_files(figures)) == 3  # two complete, one just created
    assert list(figures.iterdir()) == []


def test_the_figure_batch_command_leaves_none_of_its_figures_when_one_fails(tmp_path, monkeypatch, capsys):
    import json

    from ikrl import cli

    specs = _trajectory_specs(tmp_path)
    _disk_full_at_the_second_figure(monkeypatch)
    code = cli.main(["figure", "batch", "--specs", json.dumps(specs)])
    error = capsys.readouterr().err
    assert code == 2 and error.count("\n") == 1 and "Traceback" not in error, error
    assert f"cannot write {specs[1]['out']}: No space left on device" in error
    assert list((tmp_path / "figs").iterdir()) == []
