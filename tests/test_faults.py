"""Surviving faults: resume states, corrupt and malicious files, killed jobs and a killed Snakemake.

The unit tests (fast) check that a resumed SAC or latent-model run ends bit-identical to an
uninterrupted one, that another run's resume state is refused, and that every loader refuses a
truncated, garbage or code-carrying file by name. The ``slow`` tests run the smoke config's jobs
in a copied project and kill them for real (SIGTERM, SIGKILL, SIGKILL to Snakemake).
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from killed_write import kill_inside_a_write
from workflow_run import (
    copy_project,
    ikrl_pids,
    job_runs,
    pid_alive,
    seed_runs,
    snakemake,
    start_snakemake,
    wait_for,
)

from ikrl import archive, attempts
from ikrl.data import generate_dataset, load_dataset, save_dataset
from ikrl.latent import LatentConfig, train_latent
from ikrl.latent.checkpoint import load_checkpoint as load_latent_checkpoint
from ikrl.resume import discard, progress_path, read_progress
from ikrl.sac import SACConfig, load_checkpoint, train_sac

ENV = {"n_time_steps": 20}
SAC = SACConfig(
    actor_hidden=(16, 16),
    critic_hidden=(16, 16),
    batch_size=8,
    buffer_size=150,  # 10 episodes x 20 steps: the ring wraps before the kill
    start_buffer_size=20,
    random_steps=30,
    schedule="step",
    n_episodes=10,
)


class Killed(Exception):
    """Stands in for a kill: raised by the logger after an episode / epoch."""


class KillAt:
    """A metrics logger that 'kills' the run when it sees step ``at``; records what it got."""

    def __init__(self, at: int | None = None) -> None:
        self.at, self.steps = at, []

    def log_metrics(self, metrics, step=None) -> None:
        self.steps.append(step)
        if step == self.at:
            raise Killed(step)


def sac_state(result) -> dict[str, torch.Tensor]:
    state = result.agent.state_dict()
    tensors = {f"{net}.{k}": v for net in ("actor", "critic", "critic_target") for k, v in state[net].items()}
    for name, opt in state["optimizers"].items():
        for k, v in opt.items():
            tensors[f"opt.{name}.{k}"] = v if isinstance(v, torch.Tensor) else torch.tensor(v)
    tensors["log_alpha"] = torch.tensor(state["log_alpha"], dtype=torch.float64)
    return tensors


def assert_same_state(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> None:
    assert a.keys() == b.keys()
    different = [k for k in a if not torch.equal(a[k], b[k])]
    assert not different, different


# ------------------------------------------------------------------------------ SAC resume


@pytest.mark.numerics
def test_sac_resume_is_bit_identical_to_an_uninterrupted_run(tmp_path):
    reference = train_sac(SAC, 2, seed=3, env_kwargs=ENV)

    resume = tmp_path / "resume.pt"
    with pytest.raises(Killed):  # checkpoints after episodes 3 and 6, killed after episode 7
        train_sac(SAC, 2, seed=3, env_kwargs=ENV, logger=KillAt(7), resume=resume, checkpoint_interval=3)
    assert resume.exists() and read_progress(resume) == 7

    infos, logger = [], KillAt()
    resumed = train_sac(SAC, 2, seed=3, env_kwargs=ENV, logger=logger, resume=resume, checkpoint_interval=3,
                        on_resume=infos.append)  # fmt: skip
    assert [(i.completed, i.reached, i.redone) for i in infos] == [(6, 7, 1)]
    assert logger.steps == list(range(1, 11))  # the restored rows are replayed, then 7..10 run
    pd.testing.assert_frame_equal(resumed.history, reference.history, check_exact=True)
    assert (resumed.episodes, resumed.env_steps, resumed.updates) == (10, reference.env_steps, reference.updates)
    assert_same_state(sac_state(resumed), sac_state(reference))
    leftover = tmp_path / ".resume.pt.abc123.partial.pt"  # what a SIGKILL during a write leaves
    leftover.write_bytes(b"half")
    discard(resume)
    assert not resume.exists() and not progress_path(resume).exists() and not leftover.exists()


@pytest.mark.numerics
def test_sac_resume_with_the_episode_schedule(tmp_path):
    config = SAC.replace(schedule="episode", train_iterations=5, n_episodes=6)
    reference = train_sac(config, 3, seed=0, env_kwargs=ENV)
    resume = tmp_path / "resume.pt"
    with pytest.raises(Killed):
        train_sac(config, 3, seed=0, env_kwargs=ENV, logger=KillAt(5), resume=resume, checkpoint_interval=2)
    resumed = train_sac(config, 3, seed=0, env_kwargs=ENV, resume=resume, checkpoint_interval=2)
    pd.testing.assert_frame_equal(resumed.history, reference.history, check_exact=True)
    assert_same_state(sac_state(resumed), sac_state(reference))


def test_sac_refuses_the_resume_state_of_another_run(tmp_path):
    resume = tmp_path / "resume.pt"
    with pytest.raises(Killed):
        train_sac(SAC, 2, seed=3, env_kwargs=ENV, logger=KillAt(4), resume=resume, checkpoint_interval=3)
    for kwargs, named in (
        ({"seed": 4}, "seed"),
        ({"config": SAC.replace(lr_q=2e-3)}, "config"),
        ({"env_kwargs": {"n_time_steps": 30}}, "env_kwargs"),
    ):
        args = {"config": SAC, "n_joints": 2, "seed": 3, "env_kwargs": ENV, **kwargs}
        with pytest.raises(
            ValueError, match=rf"resume state .*resume.pt belongs to another run \(differs in \['{named}'\]"
        ):
            train_sac(**args, resume=resume, checkpoint_interval=3)
    with pytest.raises(ValueError, match=r"differs in .*n_joints"):  # another N: the shapes differ as well
        train_sac(SAC, 3, seed=3, env_kwargs=ENV, resume=resume)


def test_without_an_interval_nothing_is_written(tmp_path):
    resume = tmp_path / "resume.pt"
    train_sac(SAC.replace(n_episodes=3), 2, seed=0, env_kwargs=ENV, resume=resume, checkpoint_interval=0)
    assert not resume.exists() and not progress_path(resume).exists()


# --------------------------------------------------------------------------- latent resume


@pytest.fixture(scope="module")
def dataset_file(tmp_path_factory):
    dataset = generate_dataset(2, "target_gaussian", seed=0, target_mode="position",
                               sizes={"train": 120, "val": 40, "test": 40})  # fmt: skip
    return save_dataset(tmp_path_factory.mktemp("data") / "N2.npz", dataset)


LATENT = LatentConfig(n_joints=2, kind="vae", latent_dim=2, num_epochs=9, batch_size=50, val_interval=2, shuffle=True)


@pytest.mark.numerics
def test_latent_resume_is_bit_identical_to_an_uninterrupted_run(tmp_path, dataset_file):
    reference = train_latent(LATENT, dataset_file, tmp_path / "reference", seed=1)

    out = tmp_path / "resumed"
    resume = out / "resume.pt"
    # validations after epochs 0, 2, 4, ... (0-based); states after 3 and 6 epochs; killed in epoch 6's validation
    with pytest.raises(Killed):
        train_latent(LATENT, dataset_file, out, seed=1, logger=KillAt(6), resume=resume, checkpoint_interval=3)
    assert resume.exists() and not (out / "best.pt").exists()
    infos = []
    resumed = train_latent(LATENT, dataset_file, out, seed=1, resume=resume, checkpoint_interval=3,
                           on_resume=infos.append)  # fmt: skip
    assert [(i.completed, i.reached) for i in infos] == [(6, 7)]  # epochs 0..5 kept, 6 redone
    pd.testing.assert_frame_equal(resumed.history, reference.history, check_exact=True)
    assert resumed.best_epoch == reference.best_epoch
    for role in ("best", "last"):
        a = load_latent_checkpoint(out / f"{role}.pt")
        b = load_latent_checkpoint(tmp_path / "reference" / f"{role}.pt")
        assert_same_state(a["state_dict"], b["state_dict"])
        assert a["metadata"]["val_loss"] == b["metadata"]["val_loss"]


def test_latent_refuses_the_resume_state_of_another_run(tmp_path, dataset_file):
    resume = tmp_path / "resume.pt"
    with pytest.raises(Killed):
        train_latent(LATENT, dataset_file, tmp_path, seed=1, logger=KillAt(4), resume=resume, checkpoint_interval=2)
    with pytest.raises(ValueError, match=r"belongs to another run \(differs in \['config'\]"):
        train_latent(LATENT.replace(learning_rate=0.01), dataset_file, tmp_path, seed=1, resume=resume)
    with pytest.raises(ValueError, match=r"belongs to another run \(differs in \['seed'\]"):
        train_latent(LATENT, dataset_file, tmp_path, seed=2, resume=resume)


# ------------------------------------------------------------------------- corrupt files


class _RunsCode:
    """Unpickling this runs a shell command: what weights_only loading must refuse."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _damaged_copies(good: Path, tmp_path: Path) -> list[Path]:
    truncated = tmp_path / f"truncated{good.suffix}"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    garbage = tmp_path / f"garbage{good.suffix}"
    garbage.write_bytes(b"\x00garbage, not a file of ours" * 10)
    empty = tmp_path / f"empty{good.suffix}"
    empty.write_bytes(b"")
    return [truncated, garbage, empty]


def _malicious(tmp_path: Path, payload_for) -> tuple[Path, Path]:
    marker = tmp_path / "code-ran"
    evil = tmp_path / "evil.pt"
    torch.save(payload_for(_RunsCode(marker)), evil)
    return evil, marker


@pytest.fixture(scope="module")
def sac_checkpoint(tmp_path_factory):
    path = tmp_path_factory.mktemp("sac") / "policy.pt"
    train_sac(SAC.replace(n_episodes=2), 2, seed=0, env_kwargs=ENV, checkpoint=path)
    return path


def test_sac_checkpoint_loader_names_damaged_and_refuses_pickled_code(sac_checkpoint, tmp_path):
    for bad in _damaged_copies(sac_checkpoint, tmp_path):
        with pytest.raises(ValueError, match=rf"checkpoint {bad} is unreadable \(corrupt or truncated\?\)"):
            load_checkpoint(bad)
    good = torch.load(sac_checkpoint, weights_only=True)
    evil, marker = _malicious(tmp_path, lambda code: {**good, "config": code})
    with pytest.raises(ValueError, match=rf"checkpoint {evil} refused: it holds pickled Python objects"):
        load_checkpoint(evil)
    assert not marker.exists()  # the command never ran


def test_latent_checkpoint_loader_names_damaged_and_refuses_pickled_code(tmp_path, dataset_file):
    config = LATENT.replace(num_epochs=2)
    result = train_latent(config, dataset_file, tmp_path / "run", seed=0)
    for bad in _damaged_copies(result.best_checkpoint, tmp_path):
        with pytest.raises(ValueError, match=rf"latent checkpoint {bad} is unreadable"):
            load_latent_checkpoint(bad)
    evil, marker = _malicious(tmp_path, lambda code: {"format_version": 1, "state_dict": {}, "metadata": code})
    with pytest.raises(ValueError, match=rf"latent checkpoint {evil} refused: it holds pickled Python objects"):
        load_latent_checkpoint(evil)
    assert not marker.exists()


def test_resume_state_loader_refuses_damaged_and_pickled_code(tmp_path):
    resume = tmp_path / "resume.pt"
    with pytest.raises(Killed):
        train_sac(SAC, 2, seed=0, env_kwargs=ENV, logger=KillAt(4), resume=resume, checkpoint_interval=3)
    for bad in _damaged_copies(resume, tmp_path):
        with pytest.raises(ValueError, match=rf"resume state {bad} is unreadable"):
            train_sac(SAC, 2, seed=0, env_kwargs=ENV, resume=bad)
    evil, marker = _malicious(tmp_path, lambda code: {"format": "ikrl.sac.resume", "rows": code})
    with pytest.raises(ValueError, match=rf"resume state {evil} refused: it holds pickled Python objects"):
        train_sac(SAC, 2, seed=0, env_kwargs=ENV, resume=evil)
    assert not marker.exists()


def test_dataset_loader_names_damaged_files_and_refuses_pickles(dataset_file, tmp_path):
    for bad in _damaged_copies(dataset_file, tmp_path):
        with pytest.raises(ValueError, match=rf"{bad}: not a readable ikrl dataset"):
            load_dataset(bad)
    marker = tmp_path / "code-ran"
    evil = tmp_path / "evil.npz"
    with np.load(dataset_file) as npz:
        arrays = dict(npz)
    arrays["q"] = np.array([_RunsCode(marker)], dtype=object)  # an object array is stored as a pickle
    np.savez(evil, **arrays)
    with pytest.raises(ValueError, match=rf"{evil}: not a readable ikrl dataset .*pickled objects, which are refused"):
        load_dataset(evil)
    assert not marker.exists()


# ------------------------------------------------------------------- killed jobs (slow)
# The smoke config with one longer SAC run that writes a resume state every 3 episodes, in a
# copied project with the default SQLite store (its schema copied from a template: MLflow's
# migrations are slow). Each Snakemake start is slow too, so each test is one sequence.

FAULTS = "ikrl-faults"
SAC_DIR = "results/faults/sac/baseline/N2_seed0"
POLICY = f"{SAC_DIR}/policy.pt"
EVALUATION = "results/faults/evaluation/baseline/N2_seed0.csv"
N_EPISODES, INTERVAL = 30, 3  # the kills come after episodes 5 and 8, inside the training loop (kill_past)


@pytest.fixture(scope="module")
def faults_schema_db(tmp_path_factory, monkeypatch_module):
    from ikrl import tracking

    root = tmp_path_factory.mktemp("schema")
    monkeypatch_module.delenv("MLFLOW_TRACKING_URI", raising=False)
    tracking.init_tracking(FAULTS, root)
    return root / "mlflow.db"


@pytest.fixture(scope="module")
def monkeypatch_module():
    with pytest.MonkeyPatch.context() as patch:
        yield patch


def faults_project(tmp_path: Path, faults_schema_db: Path, checkpoint_interval: int = INTERVAL) -> Path:
    import shutil

    import yaml

    project = copy_project(tmp_path / "project")
    shutil.copyfile(faults_schema_db, project / "mlflow.db")
    config = yaml.safe_load((project / "config/smoke.yaml").read_text())
    config["name"], config["mlflow"] = "faults", {"experiment": FAULTS}
    config["sac"].update(seeds=[0], train_n_time_steps=25, checkpoint_interval=checkpoint_interval)
    config["sac"]["hyperparameters"].update(n_episodes=N_EPISODES)
    (project / "config/faults.yaml").write_text(yaml.safe_dump(config))
    return project


def run_faults(project: Path, target: str = POLICY) -> subprocess.CompletedProcess:
    return snakemake(project, "--cores", "2", target, "--configfile", "config/faults.yaml")


def start_faults(project: Path, target: str = POLICY) -> subprocess.Popen:
    return start_snakemake(project, "--cores", "2", target, "--configfile", "config/faults.yaml",
                           log=project / "background-snakemake.log")  # fmt: skip


def faults_client(project: Path):
    from mlflow import MlflowClient

    return MlflowClient(f"sqlite:///{project / 'mlflow.db'}")


def runs_of(project: Path, rule: str) -> list:
    runs = job_runs(faults_client(project), FAULTS)
    return sorted((r for r in runs if r.data.tags["snakemake.rule"] == rule), key=lambda r: r.info.start_time)


def kill_past(project: Path, proc: subprocess.Popen, episode: int, signum: int) -> tuple[int, int]:
    """Once the train_sac job has finished ``episode`` episodes (and has a resume state), send ``signum``.

    Returns the job's pid and the episode its progress file showed just before the signal.
    """
    resume = project / SAC_DIR / "resume.pt"
    (pid,) = wait_for(lambda: ikrl_pids(project, "train-sac"), 120, "the train_sac job", proc)

    # The job is held still (SIGSTOP) while its progress is read, and signalled before it goes on: a loaded
    # host may not run this test for a while, and the signal must land inside the training loop.
    def stopped_past() -> int | None:
        os.kill(pid, signal.SIGSTOP)
        done = read_progress(resume)
        if resume.exists() and done is not None and done >= episode:
            return done
        os.kill(pid, signal.SIGCONT)
        return None

    try:
        seen = wait_for(stopped_past, 120, f"episode {episode} with a resume state", proc)
        assert seen < N_EPISODES, f"the job ran all {N_EPISODES} episodes before it could be signalled"
        os.kill(pid, signum)
    finally:
        with contextlib.suppress(ProcessLookupError):  # after SIGKILL it may be gone already
            os.kill(pid, signal.SIGCONT)
    assert proc.wait(timeout=120) != 0  # the job failed, so did the invocation
    return pid, seen


def assert_no_declared_output(project: Path, *, partial_files: bool = False) -> None:
    """No output of the killed job; no temporary file either, unless a SIGKILL may have cut a write short
    (``partial_files``: nothing can remove those until the job's next run)."""
    for name in ("policy.pt", "history.csv"):
        assert not (project / SAC_DIR / name).exists(), name
    if not partial_files:
        assert not list((project / SAC_DIR).glob(".*.partial*"))


def resume_points(killed_at: int) -> set[tuple[int, int]]:
    """(episode resumed from, episodes redone) a rerun may report after a kill when the progress file showed
    ``killed_at``: the last resume state before it; or, where the next episode completed a state and the kill
    came before its progress mark (``ikrl.sac.loop`` writes the state first), that state with nothing redone."""
    points = {(INTERVAL * (killed_at // INTERVAL), killed_at % INTERVAL)}
    if (killed_at + 1) % INTERVAL == 0:
        points.add((killed_at + 1, 0))
    return points


def resumed_at(project: Path) -> tuple[int, int]:
    """(episode resumed from, episodes redone) as the last attempt's job log reports them."""
    log = (project / "logs/faults/train_sac/baseline_N2_seeds0.log").read_text()
    match = re.search(r"resuming from .*resume\.pt after episode (\d+); .*episodes redone: (\d+)", log)
    assert match, log[-2000:]
    return int(match[1]), int(match[2])


def cleanup(project: Path, monkeypatch, capsys, *flags: str) -> str:
    from ikrl.cli import main

    monkeypatch.chdir(project)
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    capsys.readouterr()
    assert main(["mlflow-cleanup", *flags]) == 0
    return capsys.readouterr().out


@pytest.mark.slow
def test_killed_sac_job_sigkill_then_sigterm_reruns_resume(tmp_path, faults_schema_db, monkeypatch, capsys):
    """SIGKILL: the run stays RUNNING until mlflow-cleanup marks it; SIGTERM: KILLED. Both reruns resume."""
    project = faults_project(tmp_path, faults_schema_db)
    resume = project / SAC_DIR / "resume.pt"

    # 1. SIGKILL two episodes after the first resume state.
    proc = start_faults(project)
    try:
        pid, _ = kill_past(project, proc, INTERVAL + 2, signal.SIGKILL)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    assert_no_declared_output(project, partial_files=True)  # the kill may have landed inside a write
    killed_write = kill_inside_a_write(resume)  # and here it surely did, as far as the rerun can tell
    (orphan,) = runs_of(project, "train_sac")
    assert orphan.info.status == "RUNNING"  # nobody could close it
    assert orphan.data.tags["ikrl.pid"] == str(pid) and orphan.data.tags["ikrl.host"]
    dry = cleanup(project, monkeypatch, capsys)
    assert orphan.info.run_id in dry and "dry run" in dry
    # the job's run and its seed's nested run (the workflow's parent run ended FAILED, onerror)
    assert "2 orphaned RUNNING run(s) left unchanged" in dry
    assert runs_of(project, "train_sac")[0].info.status == "RUNNING"
    applied = cleanup(project, monkeypatch, capsys, "--experiment", FAULTS, "--apply")
    assert orphan.info.run_id in applied
    (marked,) = runs_of(project, "train_sac")
    assert marked.info.status == "FAILED" and f"process {pid}" in marked.data.tags["error"]

    # 2. The rerun resumes from that state; SIGTERM it once it has written a newer one.
    killed_at = read_progress(resume)
    proc = start_faults(project)
    try:
        _, seen = kill_past(project, proc, 2 * INTERVAL + 2, signal.SIGTERM)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    resumed_from, redone = resumed_at(project)
    assert (resumed_from, redone) in resume_points(killed_at)
    assert not killed_write.exists()  # the rerun removed the killed write's temporary file
    assert_no_declared_output(project)
    second = runs_of(project, "train_sac")[-1]
    assert second.info.status == "KILLED" and "SIGTERM" in second.data.tags["error"]
    assert second.data.params["resumed_from_episode"] == str(resumed_from)

    # 3. The last rerun resumes again and completes; the state is gone afterwards.
    killed_at = read_progress(resume)
    assert killed_at >= seen
    rerun = run_faults(project)
    assert rerun.returncode == 0, rerun.stdout[-3000:] + rerun.stderr[-3000:]
    resumed_from, redone = resumed_at(project)
    assert (resumed_from, redone) in resume_points(killed_at)
    history = pd.read_csv(project / SAC_DIR / "history.csv")
    assert history["episode"].tolist() == list(range(1, N_EPISODES + 1))
    assert not resume.exists() and not progress_path(resume).exists()
    final = runs_of(project, "train_sac")[-1]
    assert final.info.status == "FINISHED" and final.data.tags["resumed"] == "true"
    assert (final.data.params["resumed_from_episode"], final.data.params["episodes_redone"]) == (
        str(resumed_from), str(redone))  # fmt: skip
    # the new run's seed run's metrics cover the whole history, the restored episodes included
    (seed_run,) = [r for r in seed_runs(faults_client(project), FAULTS)
                   if r.data.tags["mlflow.parentRunId"] == final.info.run_id]  # fmt: skip
    assert seed_run.info.status == "FINISHED" and seed_run.data.tags["population.seed"] == "0"
    steps = [m.step for m in faults_client(project).get_metric_history(seed_run.info.run_id, "score_per_step")]
    assert sorted(steps) == list(range(1, N_EPISODES + 1))
    # the job's times count its three attempts: the two killed ones from the ledger beside its benchmark
    benchmark = project / "results/faults/benchmarks/train_sac/baseline_N2_seeds0.tsv"
    earlier = attempts.earlier_cost(benchmark)
    assert earlier.attempts == 2 and not earlier.unrecorded and earlier.cpu_seconds > 0
    times = archive.job_times(benchmark.parent.parent).set_index("rule").loc["train_sac"]
    assert times["resumed_jobs"] == 1 and times["unrecorded_jobs"] == 0
    assert times["cpu_seconds"] == pytest.approx(archive.read_benchmark(benchmark)["cpu_time"], abs=0.01)
    assert times["cpu_seconds"] > float(pd.read_csv(benchmark, sep="\t")["cpu_time"].iloc[0])
    print(f"SIGTERM after episode {killed_at}: resumed from {resumed_from}, {redone} episode(s) redone")


@pytest.mark.slow
def test_sigkill_to_snakemake_then_a_checkpoint_with_pickled_code(tmp_path, faults_schema_db, monkeypatch, capsys):
    """Snakemake killed mid-job: the rerun redoes the job it never saw end. Then a planted checkpoint
    with pickled code fails its evaluation job by name, without running the code."""
    project = faults_project(tmp_path, faults_schema_db, checkpoint_interval=0)
    proc = start_faults(project)
    try:
        (pid,) = wait_for(lambda: ikrl_pids(project, "train-sac"), 120, "the train-sac job", proc)
        # mid-job for Snakemake too: it marks the job's outputs incomplete around the job's start, not
        # before it (a kill before the mark left a rerun with "Nothing to be done", seen on a loaded host)
        incomplete = project / ".snakemake" / "incomplete"
        wait_for(lambda: incomplete.is_dir() and any(incomplete.iterdir()), 60, "Snakemake's incomplete mark", proc)
        os.kill(proc.pid, signal.SIGKILL)  # Snakemake only: its job runs on as an orphan
        proc.wait(timeout=30)
        wait_for(lambda: not pid_alive(pid), 120, "the orphaned job to end")
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    # The orphan completed its outputs, but Snakemake never recorded the job as done,
    assert (project / POLICY).exists()
    assert [r.info.status for r in runs_of(project, "train_sac")] == ["FINISHED"]
    # nor closed the workflow's parent run: cleanup finds it (its process, Snakemake, is gone).
    (parent,) = [r for r in faults_client(project).search_runs([runs_of(project, "train_sac")[0].info.experiment_id])
                 if "snakemake.rule" not in r.data.tags]  # fmt: skip
    assert parent.info.status == "RUNNING"
    assert parent.info.run_id in cleanup(project, monkeypatch, capsys)

    assert snakemake(project, "--unlock", "--configfile", "config/faults.yaml").returncode == 0  # its stale lock
    rerun = run_faults(project)
    assert rerun.returncode == 0, rerun.stdout[-3000:] + rerun.stderr[-3000:]
    # rerun-incomplete: the job is redone, its complete-looking outputs not trusted
    assert "rule train_sac:" in rerun.stdout + rerun.stderr
    assert [r.info.status for r in runs_of(project, "train_sac")] == ["FINISHED", "FINISHED"]

    marker = tmp_path / "code-ran"
    policy = project / POLICY
    torch.save({**torch.load(policy, weights_only=True), "actor_kwargs": _RunsCode(marker)}, policy)
    failed = run_faults(project, EVALUATION)
    assert failed.returncode != 0
    assert not marker.exists()  # never unpickled
    assert not (project / EVALUATION).exists()
    log = (project / "logs/faults/evaluate_policy/baseline_N2_seeds0.log").read_text()
    assert f"checkpoint {POLICY} refused: it holds pickled Python objects" in log
    evaluations = runs_of(project, "evaluate_policy")
    assert [r.info.status for r in evaluations] == ["FAILED"]
    assert f"{POLICY} refused" in evaluations[-1].data.tags["error"]


def test_orphaned_runs_are_told_apart_by_host_pid_and_start_time(tmp_path, faults_schema_db, monkeypatch):
    import shutil

    from ikrl import tracking
    from ikrl.process import HOST_TAG, PID_TAG, START_TAG

    shutil.copyfile(faults_schema_db, tmp_path / "mlflow.db")
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    exited = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead = exited.stdout.strip()
    runs = {
        "alive": {},  # tagged with this (live) process
        "gone": {PID_TAG: dead},
        "pid reused": {START_TAG: "1"},  # this pid, but another process's start time
        "other host": {HOST_TAG: "elsewhere", PID_TAG: dead},
        "finished": {PID_TAG: dead},
    }
    ids = {name: tracking.start_parent_run(FAULTS, tmp_path, name, tags=tags) for name, tags in runs.items()}
    tracking.end_parent_run(ids["finished"], "FINISHED", tmp_path)
    orphans = tracking.orphaned_runs(tmp_path, [FAULTS])
    assert sorted(run.info.run_name for run in orphans) == ["gone", "pid reused"]
    for run in orphans:
        tracking.mark_orphaned(run, tmp_path)
    assert tracking.orphaned_runs(tmp_path) == []
    from mlflow import MlflowClient

    client = MlflowClient(tracking.resolve_tracking_uri(tmp_path))
    assert client.get_run(ids["gone"]).info.status == "FAILED"
    assert client.get_run(ids["alive"]).info.status == "RUNNING"
