"""MLflow runs of a workflow invocation: its parent run (:func:`start_parent_run` / :func:`end_parent_run`, its id
handed to the jobs in ``PARENT_RUN_ENV``), each job's run as its rule asks for it (:func:`workflow_job_run`), the
commit they record (:func:`git_commit`), and runs left RUNNING by a process killed with SIGKILL
(:func:`orphaned_runs`, :func:`mark_orphaned`; a job closes its own earlier attempts' when it starts again).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import subprocess
import sys
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ikrl.process import GONE, HOST_TAG, PID_TAG, hostname, process_state
from ikrl.tracking import store
from ikrl.tracking.runs import JobRun, complete_tags, open_job_run
from ikrl.tracking.store import PathLike

if TYPE_CHECKING:
    from mlflow import MlflowClient

_log = logging.getLogger(__name__)

# The workflow opens the parent run in onstart and hands its id to the jobs through this variable.
PARENT_RUN_ENV = "IKRL_MLFLOW_PARENT_RUN_ID"


# --------------------------------------------------------------------- parent run


def start_parent_run(
    experiment_name: str,
    project_root: PathLike,
    run_name: str,
    tags: Mapping[str, Any] | None = None,
) -> str:
    """Open the run that stands for one workflow invocation; return its id.

    It stays RUNNING until :func:`end_parent_run`; pass its id to the jobs as
    ``parent_run_id``.
    """
    client = store.open_client(project_root)
    exp_id = store.lookup_experiment(client, experiment_name)
    run = store.retry(client.create_run, exp_id, run_name=run_name, tags=complete_tags(tags))
    return run.info.run_id


def end_parent_run(
    run_id: str,
    status: str = "FINISHED",
    project_root: PathLike = ".",
) -> None:
    """Close the workflow's parent run with ``status`` (FINISHED, FAILED or KILLED).

    ``project_root`` must be the one given to :func:`start_parent_run`; the
    default, the current directory, is the workflow's working directory in
    Snakemake's ``onsuccess``/``onerror`` hooks.
    """
    from mlflow.entities import RunStatus

    status = status.upper()
    RunStatus.from_string(status)  # fail on a typo before touching the store
    store.retry(store.open_client(project_root).set_terminated, run_id, status=status)


# --------------------------------------------------------------------------- git


def git_commit(project_root: PathLike, exclude: PathLike | None = None) -> str:
    """HEAD's commit hash, with ``-dirty`` if tracked files changed (outside ``exclude``, a path under the
    project: what the calling job itself replaces); else ``unknown``."""

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", os.fspath(project_root), *args],
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout.strip()

    root = Path(os.path.abspath(project_root))
    if exclude is not None and not Path(os.path.abspath(root / exclude)).is_relative_to(root):
        exclude = None  # outside the project (git refuses such a pathspec): nothing of it is tracked here
    try:
        commit = git("rev-parse", "HEAD")
        # Untracked files (outputs, mlflow.db) do not make the code dirty.
        pathspec = [] if exclude is None else ["--", ".", f":(exclude){os.fspath(exclude)}"]
        dirty = git("status", "--porcelain", "--untracked-files=no", *pathspec)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{commit}-dirty" if dirty else commit


# ------------------------------------------------------------------ orphaned runs


def orphaned_runs(project_root: PathLike, experiment_names: Iterable[str] | None = None) -> list[Any]:
    """RUNNING runs whose process is gone: killed with SIGKILL (or its machine died).

    Judged by the runs' ``ikrl.host`` / ``ikrl.pid`` / ``ikrl.pid_start`` tags, so only runs
    started on this host are found; runs of other hosts and live processes are left alone.
    ``experiment_names`` None: every active experiment.
    """
    client = store.open_client(project_root)
    if experiment_names is None:
        ids = [exp.experiment_id for exp in store.retry(client.search_experiments)]
    else:
        ids = [store.lookup_experiment(client, name) for name in experiment_names]
    if not ids:
        return []
    runs = store.retry(client.search_runs, ids, filter_string=_RUNNING, max_results=_MAX_SEARCH_RESULTS)
    return _gone(runs)


def mark_orphaned(run: Any, project_root: PathLike, status: str = "FAILED") -> None:
    """End an orphaned run with ``status``, saying why in its ``error`` tag."""
    _mark_gone(store.open_client(project_root), run, status, "marked by ikrl mlflow-cleanup")


_RUNNING = "attributes.status = 'RUNNING'"
_MAX_SEARCH_RESULTS = 50_000  # the most one search of MLflow's stores returns


def _gone(runs: Iterable[Any]) -> list[Any]:
    """The runs whose recorded process is gone (on this host): the one test of it, :func:`process_state`."""
    return [run for run in runs if process_state(run.data.tags) == GONE]


def _mark_gone(client: MlflowClient, run: Any, status: str, marked_by: str) -> None:
    tags = run.data.tags
    reason = f"process {tags.get(PID_TAG)} on {tags.get(HOST_TAG)} is gone (killed with SIGKILL?); {marked_by}"
    store.retry(client.set_tag, run.info.run_id, "error", reason)
    store.retry(client.set_terminated, run.info.run_id, status=status)


def _filter_value(value: str) -> bool:
    # MLflow's filter strings have no escapes: a value with a quote or backslash is compared here instead.
    return not any(char in value for char in "'\"\\")


def _close_gone_runs_of(client: MlflowClient, exp_id: str, job_tags: Mapping[str, str], label: str) -> int:
    """Mark FAILED the RUNNING runs of the same job (``job_tags``: its rule and wildcard tags, as tagged) that a
    process now gone left behind on this host: a SIGKILLed earlier attempt's job run and its seed runs, which
    carry the job's tags too. One search, filtered by status, host and those tags; says so in one line on stderr.
    Returns how many runs it marked."""
    wanted = {HOST_TAG: hostname(), **job_tags}
    terms = [_RUNNING] + [
        f"tags.`{key}` = '{value}'" for key, value in wanted.items() if "`" not in key and _filter_value(value)
    ]
    runs = store.retry(client.search_runs, [exp_id], filter_string=" AND ".join(terms), max_results=_MAX_SEARCH_RESULTS)
    same_job = [run for run in runs if all(run.data.tags.get(key) == value for key, value in wanted.items())]
    gone = _gone(same_job)
    for run in gone:
        _mark_gone(client, run, "FAILED", f"marked when the job started again (process {os.getpid()})")
    if gone:
        pids = sorted({run.data.tags[PID_TAG] for run in gone}, key=int)  # GONE: a pid of digits
        print(
            f"ikrl: marked FAILED {len(gone)} run{'s' * (len(gone) != 1)} of {label} left RUNNING by "
            f"process{'es' * (len(pids) != 1)} {', '.join(pids)} (gone)",
            file=sys.stderr,
            flush=True,
        )
    return len(gone)


# ------------------------------------------------------------------ a workflow job's run


@contextlib.contextmanager
def workflow_job_run(job_description: str, project_root: PathLike, params: Mapping[str, Any]) -> Iterator[JobRun]:
    """The MLflow run of one workflow job, from the ``--job`` JSON its rule passes (experiment, config name,
    rule, wildcards): named after the rule and its wildcards, tagged with them, the config and the git commit,
    nested under the workflow's parent run (``PARENT_RUN_ENV``). ValueError for a malformed description.

    Before it opens its run, it marks FAILED the runs of the same job (rule and wildcards) that an earlier
    attempt killed with SIGKILL left RUNNING on this host (:func:`_close_gone_runs_of`), and says so on stderr;
    runs of a live process or of another host stay as they are (``ikrl mlflow-cleanup`` covers the rest)."""
    try:
        job: dict[str, Any] = json.loads(job_description)
        rule, wildcards = job["rule"], job.get("wildcards", {})
        experiment, config_name = job["experiment"], job["config_name"]
    except (json.JSONDecodeError, KeyError, TypeError) as error:
        raise ValueError(f"--job must be a JSON object with experiment, config_name and rule: {error}") from error
    tags = {
        "snakemake.rule": rule,
        "config": config_name,
        "git_commit": git_commit(project_root),
        **{f"wildcard.{key}": value for key, value in wildcards.items()},
    }
    run_name = "-".join([rule, *(f"{key}={value}" for key, value in wildcards.items())])
    client = store.open_client(project_root)
    from mlflow.exceptions import MlflowException  # imported with the client, after the probe

    exp_id = store.lookup_experiment(client, experiment)
    job_tags = {
        key: value
        for key, value in complete_tags(tags).items()
        if key == "snakemake.rule" or key.startswith("wildcard.")
    }
    label = " ".join([rule, *(f"{key}={value}" for key, value in wildcards.items())])
    try:
        _close_gone_runs_of(client, exp_id, job_tags, label)
    except MlflowException as error:  # the job runs all the same; mlflow-cleanup can close them later
        _log.warning("could not close the runs left RUNNING by earlier attempts of %s: %s", label, error)
    with open_job_run(client, exp_id, run_name, tags, params, os.environ.get(PARENT_RUN_ENV)) as run:
        yield run
