"""Running the workflow in a temporary project, and reading what it did (import: ``from workflow_run import ...``).

Shared by the end-to-end tests (``test_workflow.py``, ``test_slurm.py``) and their fixtures in ``conftest.py``.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path

from mlflow import MlflowClient
from polling import poll

from ikrl.paths import ANALYSES

PROJECT = Path(__file__).resolve().parents[1]
TABLE = "reports/table_6_1.csv"
PUBLISH = "publish"  # the results archive target: docs/results/<config>/
SMOKE = "config/smoke.yaml"
EXPERIMENT = "ikrl-smoke"
SEED_RUN_TAG = "population.seed"
# What a workflow run reads from the project (the package comes installed; the on-demand analysis rules run
# analyses/*.py).
WORKFLOW_FILES = ("Snakefile", "profiles", "workflow", "config", "analyses")


def copy_project(dest: Path) -> Path:
    dest.mkdir(parents=True, exist_ok=True)
    for name in WORKFLOW_FILES:
        copy = shutil.copytree if (PROJECT / name).is_dir() else shutil.copy2
        copy(PROJECT / name, dest / name)
    return dest


def workflow_env(tracking_uri: str | None = None, env: dict[str, str] | None = None) -> dict[str, str]:
    env = dict(os.environ if env is None else env)
    # Rules call `ikrl`: the interpreter's bin directory (the venv) comes first.
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env.pop("MLFLOW_TRACKING_URI", None)
    if tracking_uri:
        env["MLFLOW_TRACKING_URI"] = tracking_uri
    return env


def snakemake(
    project: Path,
    *args: str,
    tracking_uri: str | None = None,
    env: dict[str, str] | None = None,
    timeout: float = 900,
) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "snakemake", *args],
        cwd=project,
        env=workflow_env(tracking_uri, env),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def start_snakemake(project: Path, *args: str, log: Path) -> subprocess.Popen:
    """Snakemake in the background, in its own session (so a test can signal it and its jobs)."""
    with open(log, "wb") as handle:
        return subprocess.Popen(
            [sys.executable, "-m", "snakemake", *args],
            cwd=project,
            env=workflow_env(),
            stdout=handle,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )


def ikrl_pids(project: Path, command: str) -> list[int]:
    """Pids of ``ikrl <command>`` processes running in ``project`` (from /proc; not the shell around them)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
            cwd = os.readlink(entry / "cwd")
        except OSError:  # gone meanwhile, or not ours
            continue
        if cwd == str(project) and command.encode() in argv and any(a.endswith(b"ikrl") for a in argv):
            pids.append(int(entry.name))
    return pids


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (exited, not yet reaped) counts as gone
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def wait_for(condition: Callable[[], object], timeout: float, what: str, proc: subprocess.Popen | None = None):
    """Poll ``condition`` until it returns something truthy; fail naming ``what`` (or if ``proc`` exits)."""

    def alive() -> None:
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"process exited ({proc.returncode}) while waiting for {what}")

    return poll(condition, timeout, what, alive=alive)


def finished_steps(output: str) -> int:
    """Number of jobs Snakemake ran, from its "k of n steps (100%) done" line."""
    done = re.findall(r"(\d+) of (\d+) steps \(100%\) done", output)
    assert done, output[-3000:]
    return int(done[-1][0])


def job_key(rule: str, wildcards: dict[str, str]) -> tuple:
    return (rule, tuple(sorted(wildcards.items())))


# Rules that are no ikrl command and no MLflow run: reports/table_6_1.csv as a copy of the config's own table, and
# the analyses of trained policies (analyses/*.py: their CSV and log are their record; publish asks for them).
UNTRACKED_RULES = ("latest_table_6_1", *ANALYSES)


def untracked_jobs(output: str) -> int:
    """Jobs of ``UNTRACKED_RULES`` that Snakemake ran (each prints its rule line once)."""
    return sum(len(re.findall(rf"^\s*(?:local)?rule {rule}:$", output, flags=re.M)) for rule in UNTRACKED_RULES)


def scheduled_jobs(output: str) -> Counter:
    """The jobs Snakemake scheduled, from the ``--job '{...}'`` JSON of each printed shell command."""
    jobs = Counter()
    for text in re.findall(r"--job '(\{.*?\})'", output):
        described = json.loads(text)
        jobs[job_key(described["rule"], described["wildcards"])] += 1
    return jobs


def job_runs(client: MlflowClient, experiment_name: str = EXPERIMENT) -> list:
    """The runs of jobs (one per job), not the seed runs a population job nests under its own."""
    experiment = client.get_experiment_by_name(experiment_name)
    runs = client.search_runs([experiment.experiment_id], max_results=5000)
    return [run for run in runs if "snakemake.rule" in run.data.tags and SEED_RUN_TAG not in run.data.tags]


def seed_runs(client: MlflowClient, experiment_name: str = EXPERIMENT) -> list:
    """The per-seed runs that population jobs (train_sac, evaluate_policy, train_latent) nest under their own."""
    experiment = client.get_experiment_by_name(experiment_name)
    runs = client.search_runs([experiment.experiment_id], max_results=5000)
    return [run for run in runs if SEED_RUN_TAG in run.data.tags]


def run_keys(runs: list) -> Counter:
    """(rule, wildcards) of each job run, counted: a job with two runs shows up as 2."""
    return Counter(
        job_key(
            run.data.tags["snakemake.rule"],
            {k.removeprefix("wildcard."): v for k, v in run.data.tags.items() if k.startswith("wildcard.")},
        )
        for run in runs
    )


def lock_failures(project: Path, *outputs: str) -> list[str]:
    """Lines saying "database is locked" in Snakemake's output and every log under the project.

    ikrl.tracking retries a locked SQLite store and logs "MLflow store is locked ... retrying", which
    is not this message; "database is locked" only appears when a write gave up.
    """
    texts = [("snakemake output", text) for text in outputs]
    for pattern in ("logs/**/*.log", ".snakemake/log/*.log", ".snakemake/slurm_logs/**/*.log"):
        texts += [(str(path), path.read_text(errors="replace")) for path in project.glob(pattern)]
    return [
        f"{where}: {line.strip()}"
        for where, text in texts
        for line in text.splitlines()
        if "database is locked" in line
    ]


def check_one_finished_run_per_job(client: MlflowClient, project: Path, result: subprocess.CompletedProcess) -> list:
    """Every job Snakemake ran has exactly one MLflow run, FINISHED, under one FINISHED parent; return the runs.

    The expected jobs come from Snakemake's own output (its step count and the job description each
    printed shell command carries), so the check follows the config's job list as it changes.
    """
    output = result.stdout + result.stderr
    runs = job_runs(client)
    expected = scheduled_jobs(output)
    assert sum(expected.values()) + untracked_jobs(output) == finished_steps(output), "a job's command was not printed"
    got = run_keys(runs)
    lost, duplicated = expected - got, {key: n for key, n in got.items() if n > 1}
    assert not lost and not duplicated and got == expected, f"lost: {dict(lost)}, duplicated: {duplicated}"
    assert {run.info.status for run in runs} == {"FINISHED"}, [
        (run.info.run_name, run.info.status) for run in runs if run.info.status != "FINISHED"
    ]
    parents = {run.data.tags.get("mlflow.parentRunId") for run in runs}
    assert len(parents) == 1 and None not in parents, parents
    assert client.get_run(parents.pop()).info.status == "FINISHED"
    # every seed of a population job has one FINISHED run nested under that job's run
    by_id = {run.info.run_id: run for run in runs}
    expected_seeds = Counter(
        (run.info.run_id, seed)
        for run in runs
        if "wildcard.seeds" in run.data.tags
        for seed in run.data.tags["wildcard.seeds"].split("-")
    )
    children = seed_runs(client)
    got_seeds = Counter((run.data.tags["mlflow.parentRunId"], run.data.tags[SEED_RUN_TAG]) for run in children)
    assert got_seeds == expected_seeds, (expected_seeds - got_seeds, got_seeds - expected_seeds)
    assert all(run.info.status == "FINISHED" for run in children), [(r.info.run_name, r.info.status) for r in children]
    assert all(by_id[run.data.tags["mlflow.parentRunId"]].data.tags["snakemake.rule"] in ("train_sac", "evaluate_policy", "train_latent")
               for run in children)  # fmt: skip
    assert lock_failures(project, output) == []
    return runs
