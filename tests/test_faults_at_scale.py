"""Faults at scale: a 10-seed population job SIGKILLed twice, a disk that fills up under a latent job, the
MLflow server killed and restarted under a running job. Each must end with the outputs of an undisturbed
run, or with one clear line and nothing half-written (docs/faults.md, "Faults at scale", has the outcomes).

Slow (minutes on two cores) and opt-in: ``IKRL_SCALE_TESTS=1 pytest tests/test_faults_at_scale.py -n 0``.
The disk test mounts a small tmpfs, so it needs root (it is skipped, saying so, without).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from mlflow_server import _server_env, _stop, _wait_healthy, free_port, server_command
from workflow_run import copy_project, ikrl_pids, job_runs, seed_runs, wait_for, workflow_env

from ikrl.resume import read_progress

pytestmark = pytest.mark.skipif(
    not os.environ.get("IKRL_SCALE_TESTS"),
    reason="faults at scale: IKRL_SCALE_TESTS=1 pytest tests/test_faults_at_scale.py",
)

SEEDS = [str(seed) for seed in range(10)]  # a thesis-sized population (sac.seeds of config/thesis.yaml)
# Small networks and 20-step episodes: 150 episodes of 10 seeds train in ~25 s on one core.
SAC_HYPERPARAMETERS = {"actor_hidden": [16, 16], "critic_hidden": [16, 16], "batch_size": 8, "buffer_size": 150,
                       "start_buffer_size": 20, "random_steps": 30, "schedule": "step", "n_episodes": 150}  # fmt: skip
SAC_INTERVAL = 10  # a resume state every 10 episodes


def ikrl_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "ikrl", *args]


def run_ikrl(cwd: Path, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(ikrl_command(*args), cwd=cwd, capture_output=True, text=True, timeout=timeout)


def start_ikrl(cwd: Path, *args: str, log: Path) -> subprocess.Popen:
    with open(log, "wb") as handle:
        return subprocess.Popen(ikrl_command(*args), cwd=cwd, stdout=handle, stderr=subprocess.STDOUT)


def error_lines(stderr: str) -> list[str]:
    """The lines of a failed command that are not its progress log (``... INFO ...``)."""
    return [line for line in stderr.splitlines() if line.strip() and " INFO " not in line]


def files_under(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


# ---------------------------------------------------------------- (a) a 10-seed population SIGKILLed twice


def train_sac_args(root: Path) -> list[str]:
    return ["train-sac", "--variant", "baseline", "--n-joints", "2", "--seeds", *SEEDS,
            "--hyperparameters", json.dumps(SAC_HYPERPARAMETERS), "--n-time-steps", "20",
            "--checkpoint-interval", str(SAC_INTERVAL),
            "--history", f"{root}/s{{seed}}/history.csv", "--out", f"{root}/s{{seed}}/policy.pt"]  # fmt: skip


def test_a_ten_seed_population_killed_twice_then_finished_gives_the_undisturbed_outputs(tmp_path):
    """SIGKILL past episode 35, the rerun SIGKILLed past episode 85, the last rerun to the end: every seed's
    policy and history byte-identical to an undisturbed run's, and nothing that looks complete between."""
    undisturbed = run_ikrl(tmp_path, *train_sac_args(tmp_path / "undisturbed"))
    assert undisturbed.returncode == 0, undisturbed.stderr[-3000:]
    expected = files_under(tmp_path / "undisturbed")
    assert len(expected) == 2 * len(SEEDS)

    root = tmp_path / "killed"
    resume = root / "s0" / "resume.pt"
    reached = []
    for attempt, kill_past in enumerate((35, 85)):
        proc = start_ikrl(tmp_path, *train_sac_args(root), log=tmp_path / f"attempt{attempt}.log")
        try:
            wait_for(lambda past=kill_past: resume.exists() and (read_progress(resume) or 0) >= past, 300,
                     f"episode {kill_past} with a resume state", proc)  # fmt: skip
            os.kill(proc.pid, signal.SIGKILL)
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=60)
        assert proc.returncode == -signal.SIGKILL
        reached.append(read_progress(resume))
        left = [name for name in files_under(root) if Path(name).name in ("policy.pt", "history.csv")]
        assert left == [], f"attempt {attempt} was killed and left {left}"
    log = (tmp_path / "attempt1.log").read_text()
    resumed = re.search(r"resuming from \S+ after episode (\d+); the killed attempt had reached episode (\d+)", log)
    assert resumed and int(resumed[1]) == SAC_INTERVAL * (reached[0] // SAC_INTERVAL), log[-2000:]

    final = run_ikrl(tmp_path, *train_sac_args(root))
    assert final.returncode == 0, final.stderr[-3000:]
    resumed = re.search(r"resuming from \S+ after episode (\d+)", final.stderr)
    assert resumed and int(resumed[1]) == SAC_INTERVAL * (reached[1] // SAC_INTERVAL), final.stderr[-2000:]
    got = files_under(root)
    assert sorted(got) == sorted(expected)  # and no resume state, progress file or temporary file left
    differ = [name for name in expected if got[name] != expected[name]]
    assert differ == [], f"differ from the undisturbed run: {differ}"
    print(f"killed past episodes {reached}; resumed from {SAC_INTERVAL * (reached[0] // SAC_INTERVAL)} and "
          f"{resumed[1]}; {len(expected)} files byte-identical")  # fmt: skip


# ------------------------------------------------------------ (b) the disk fills up under a latent job

LATENT_SEEDS = ["0", "1", "2"]
LATENT_HYPERPARAMETERS = {"num_epochs": 1500, "batch_size": 500, "val_interval": 5,
                          "encoder_hidden": [32, 32], "decoder_hidden": [32, 32]}  # fmt: skip
LATENT_INTERVAL = 500  # resume states after epochs 500 and 1000: none after the disk first fills
PAGE = 4096


@pytest.fixture
def small_disk(tmp_path):
    """A 4 MiB tmpfs mounted for the test (root only), unmounted after."""
    mount = tmp_path / "disk"
    mount.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(mount)], capture_output=True,
                          text=True)  # fmt: skip
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (root needed): {made.stderr.strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def fill(disk: Path, leave: int) -> Path:
    """Fill ``disk`` with one file until ``leave`` bytes are free (0: full)."""
    filler = disk / "filler"
    filler.unlink(missing_ok=True)
    stats = os.statvfs(disk)
    size = stats.f_bavail * stats.f_frsize - leave
    with open(filler, "wb") as handle:
        with contextlib.suppress(OSError):  # a full disk: as full as it gets
            handle.write(b"\0" * size)
    return filler


def free_bytes(disk: Path) -> int:
    stats = os.statvfs(disk)
    return stats.f_bavail * stats.f_frsize


def train_latent_args(root: Path, dataset: Path) -> list[str]:
    return ["train-latent", "--kind", "vae", "--n-joints", "2", "--latent-dim", "2", "--loss", "distance",
            "--seeds", *LATENT_SEEDS, "--dataset", str(dataset), "--hyperparameters",
            json.dumps(LATENT_HYPERPARAMETERS), "--checkpoint-interval", str(LATENT_INTERVAL),
            "--history", f"{root}/s{{seed}}/history.csv", "--out", f"{root}/s{{seed}}/best.pt"]  # fmt: skip


def outputs_left(root: Path) -> list[str]:
    """Declared outputs and temporary files of writes left under ``root``."""
    return [str(p.relative_to(root)) for p in sorted(root.rglob("*"))
            if p.name in ("best.pt", "last.pt", "history.csv") or ".partial" in p.name]  # fmt: skip


def test_a_disk_that_fills_up_under_a_latent_job_fails_it_in_one_line_and_the_rerun_finishes(tmp_path, small_disk):
    """Three seeds of a VAE trained into a 4 MiB tmpfs. (1) The disk filled after the state of epoch 1000:
    the next write fails; (2) the rerun resumes with room for some seeds' checkpoints but not all; (3) with
    the space freed, the rerun finishes. (1) and (2) end in one line naming the file and "No space left on
    device", leave no checkpoint or history of any seed and keep the resume state; (3) gives the undisturbed
    run's files, byte for byte."""
    dataset = tmp_path / "dataset.npz"
    made = run_ikrl(tmp_path, "make-dataset", "--n-joints", "2", "--target-mode", "position", "--seed", "0",
                    "--train", "2000", "--val", "500", "--test", "500", "--out", str(dataset))  # fmt: skip
    assert made.returncode == 0, made.stderr[-2000:]
    undisturbed = run_ikrl(tmp_path, *train_latent_args(tmp_path / "undisturbed", dataset))
    assert undisturbed.returncode == 0, undisturbed.stderr[-3000:]
    expected = files_under(tmp_path / "undisturbed")

    root = small_disk / "latent"
    resume = root / "s0" / "resume.pt"
    proc = start_ikrl(tmp_path, *train_latent_args(root, dataset), log=tmp_path / "filled.log")
    try:
        wait_for(lambda: (read_progress(resume) or 0) > 2 * LATENT_INTERVAL, 300, "the state of epoch 1000", proc)
        filler = fill(small_disk, 0)
        assert proc.wait(timeout=120) == 2
    finally:
        with contextlib.suppress(ProcessLookupError):
            proc.kill()
    filled = error_lines((tmp_path / "filled.log").read_text())
    assert len(filled) == 1 and "Traceback" not in filled[0], filled
    assert re.fullmatch(rf"ikrl train-latent: error: cannot write {root}/\S+: No space left on device", filled[0])
    assert outputs_left(root) == [] and resume.exists()

    # Room for seed 0's two checkpoints and the progress file's rewrites, not for every seed's outputs.
    room = sum(-(-len(expected[f"s0/{name}"]) // PAGE) * PAGE for name in ("best.pt", "last.pt")) + 3 * PAGE
    filler.unlink()
    fill(small_disk, room)
    assert abs(free_bytes(small_disk) - room) <= PAGE
    cramped = run_ikrl(tmp_path, *train_latent_args(root, dataset))
    assert cramped.returncode == 2, cramped.stderr[-3000:]
    assert "resuming from" in cramped.stderr
    (line,) = error_lines(cramped.stderr)
    assert re.fullmatch(rf"ikrl train-latent: error: cannot write {root}/\S+: No space left on device", line), line
    assert outputs_left(root) == [] and resume.exists()

    (small_disk / "filler").unlink()
    final = run_ikrl(tmp_path, *train_latent_args(root, dataset))
    assert final.returncode == 0, final.stderr[-3000:]
    resumed = re.search(r"resuming from \S+ after epoch (\d+)", final.stderr)
    assert resumed and int(resumed[1]) == 2 * LATENT_INTERVAL, final.stderr[-2000:]
    got = files_under(root)
    assert sorted(got) == sorted(expected)  # the resume state and its progress file gone
    assert [name for name in expected if got[name] != expected[name]] == []
    print(f"disk full: {filled[0]}\nroom for seed 0 only: {line}")


# ---------------------------------------------------- (c) the MLflow server killed and restarted mid-job

MLFLOW_EXPERIMENT = "ikrl-scale"
SAC_DIR = "results/scale/sac/baseline/N2_seed{seed}"
MLFLOW_SEEDS = [0, 1]
MLFLOW_EPISODES = 400  # ~40 s of training for two seeds: metrics flushed every 50 episodes (8 flushes)


class RestartableServer:
    """``mlflow server`` on one port and one SQLite store, which a test can kill and start again."""

    def __init__(self, folder: Path) -> None:
        self.folder, self.port = folder, free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc: subprocess.Popen | None = None
        self.starts = 0

    def start(self) -> None:
        self.starts += 1
        log = self.folder / f"server{self.starts}.log"
        with open(log, "wb") as handle:
            self.proc = subprocess.Popen(server_command(self.folder, self.port), env=_server_env(), stdout=handle,
                                         stderr=subprocess.STDOUT, start_new_session=True)  # fmt: skip
        _wait_healthy(self.url, self.proc, log, 120)

    def kill(self) -> None:
        """SIGKILL to the server and its workers: no shutdown, connections dropped."""
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait(timeout=30)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            _stop(self.proc)


def scale_project(tmp_path: Path) -> Path:
    import yaml

    project = copy_project(tmp_path / "project")
    config = yaml.safe_load((project / "config/smoke.yaml").read_text())
    config["name"], config["mlflow"] = "scale", {"experiment": MLFLOW_EXPERIMENT}
    config["sac"].update(variants=["baseline"], seeds=MLFLOW_SEEDS, train_n_time_steps=20, learning_curve=None)
    config["sac"]["hyperparameters"] = {**SAC_HYPERPARAMETERS, "n_episodes": MLFLOW_EPISODES}
    (project / "config/scale.yaml").write_text(yaml.safe_dump(config))
    return project


@pytest.mark.parametrize("back", ["in-time", "too-late"])
def test_the_mlflow_server_killed_and_restarted_mid_job_loses_and_duplicates_nothing(tmp_path, back):
    """A train_sac job of two seeds under Snakemake against a real server; the server SIGKILLed once the job
    has logged its first metrics. ``in-time``: started again on the same port and store after 10 s, within
    MLflow's client retries (7, backoff factor 2: ~4 min); the job must wait and finish: one FINISHED run for
    the job, one per seed, every episode's metrics once, the outputs in place. ``too-late``: the client's
    retries cut to ~3 s (MLFLOW_HTTP_REQUEST_MAX_RETRIES=2, MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR=1) and the
    server started again only after the job ended; the job must fail in one line and leave no output, and
    what reached the store must hold no episode twice."""
    from mlflow import MlflowClient

    project = scale_project(tmp_path)
    server = RestartableServer(tmp_path / "server")
    server.folder.mkdir()
    targets = [f"{SAC_DIR.format(seed=s)}/policy.pt" for s in MLFLOW_SEEDS]
    env = workflow_env(server.url)
    if back == "too-late":
        env.update(MLFLOW_HTTP_REQUEST_MAX_RETRIES="2", MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR="1")
    server.start()
    try:
        client = MlflowClient(server.url)
        with open(tmp_path / "snakemake.log", "wb") as handle:
            proc = subprocess.Popen([sys.executable, "-m", "snakemake", "--cores", "2", *targets, "--configfile",
                                     "config/scale.yaml"], cwd=project, env=env, stdout=handle,
                                    stderr=subprocess.STDOUT, start_new_session=True)  # fmt: skip
        try:

            def first_metrics():
                if client.get_experiment_by_name(MLFLOW_EXPERIMENT) is None:
                    return False
                runs = seed_runs(client, MLFLOW_EXPERIMENT)
                return runs and all(client.get_metric_history(r.info.run_id, "score_per_step") for r in runs)

            wait_for(first_metrics, 300, "the seed runs' first metrics", proc)
            assert ikrl_pids(project, "train-sac"), "the job ended before the server was killed"
            server.kill()
            if back == "in-time":
                time.sleep(10)  # the job's next flush meets a dead server
                still_running = bool(ikrl_pids(project, "train-sac"))
                server.start()
                code = proc.wait(timeout=600)
            else:
                code = proc.wait(timeout=600)
                still_running = False
                server.start()
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
        job_log = next((project / "logs/scale/train_sac").glob("*.log")).read_text()
        runs = [r for r in job_runs(client, MLFLOW_EXPERIMENT) if r.data.tags["snakemake.rule"] == "train_sac"]
        seeds = seed_runs(client, MLFLOW_EXPERIMENT)
        assert len(runs) == 1 and sorted(r.data.tags["population.seed"] for r in seeds) == ["0", "1"]
        for run in seeds:  # each episode at most once; all of them when the job finished
            steps = [m.step for m in client.get_metric_history(run.info.run_id, "score_per_step")]
            assert len(steps) == len(set(steps)), f"seed {run.data.tags['population.seed']}: an episode logged twice"
            assert sorted(steps) == list(range(1, len(steps) + 1))
            if code == 0:
                assert len(steps) == MLFLOW_EPISODES
        retries = len(re.findall(r"WARNING urllib3\.connectionpool: Retrying", job_log))
        if back == "in-time":
            assert code == 0, job_log[-3000:]
            assert still_running, "the job had finished before the server came back: nothing was tested"
            assert retries > 0, "no request met the dead server: nothing was tested"
            assert [r.info.status for r in runs] == ["FINISHED"] and {r.info.status for r in seeds} == {"FINISHED"}
            for seed in MLFLOW_SEEDS:
                history = pd.read_csv(project / SAC_DIR.format(seed=seed) / "history.csv")
                assert history["episode"].tolist() == list(range(1, MLFLOW_EPISODES + 1))
        else:
            assert code != 0
            for seed in MLFLOW_SEEDS:
                assert not (project / SAC_DIR.format(seed=seed) / "policy.pt").exists()
                assert not (project / SAC_DIR.format(seed=seed) / "history.csv").exists()
            tracebacks = job_log.count("Traceback (most recent call last)")
            print(f"server killed mid-job, back too late: exit {code}, no output, {retries} retries, "
                  f"{tracebacks} tracebacks in the job log; job run {runs[0].info.status}, seed runs "
                  f"{sorted(r.info.status for r in seeds)}")  # fmt: skip
            assert tracebacks == 0, job_log[-3000:]  # one line naming the server (ikrl.tracking.TrackingServerLost)
            (line,) = [line for line in job_log.splitlines() if "error:" in line]
            assert str(server.port) in line and "stopped answering" in line, line
            return
        print(
            f"server killed mid-job, back in time: waited and finished (exit {code}; {retries} retries in the job log)"
        )
    finally:
        server.stop()
