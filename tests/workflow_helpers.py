"""Helpers for tests that run the workflow in a copied project (``from workflow_helpers import ...``)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from mlflow import MlflowClient

PROJECT = Path(__file__).resolve().parents[1]
TABLE = "reports/table_6_1.csv"


def copy_project(dest: Path) -> Path:
    dest.mkdir(parents=True, exist_ok=True)
    for name in ("workflow", "config"):
        shutil.copytree(PROJECT / name, dest / name)
    return dest


def workflow_env(tracking_uri: str | None = None) -> dict[str, str]:
    env = dict(os.environ)
    # Rules call `ikrl`: the interpreter's bin directory (the venv) comes first.
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env.pop("MLFLOW_TRACKING_URI", None)
    if tracking_uri:
        env["MLFLOW_TRACKING_URI"] = tracking_uri
    return env


def snakemake(project: Path, *args: str, tracking_uri: str | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "snakemake", *args],
        cwd=project,
        env=workflow_env(tracking_uri),
        capture_output=True,
        text=True,
        timeout=600,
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


def finished_steps(output: str) -> int:
    """Number of jobs Snakemake ran, from its "k of n steps (100%) done" line."""
    done = re.findall(r"(\d+) of (\d+) steps \(100%\) done", output)
    assert done, output[-3000:]
    return int(done[-1][0])


def job_runs(client: MlflowClient, experiment_name: str) -> list:
    experiment = client.get_experiment_by_name(experiment_name)
    runs = client.search_runs([experiment.experiment_id], max_results=5000)
    return [run for run in runs if "snakemake.rule" in run.data.tags]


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
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"process exited ({proc.returncode}) while waiting for {what}")
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")
