"""The smoke config through a real SLURM: Debian's slurm-wlm on this machine, the SLURM profile, an MLflow server.

A one-node cluster (slurmctld + slurmd on this host, ``slurm_cluster.py``) runs every job of the smoke
config as an sbatch job with the profile in ``workflow/profiles/slurm``, logging to an ``mlflow server``
on 127.0.0.1 through ``MLFLOW_TRACKING_URI``. Checked: the same Table 6.1 as a local run, and exactly
one FINISHED run per job under the workflow's parent run, which proves the tracking URI and the parent
run id reached the jobs through SLURM. Skips only where SLURM cannot be installed (no root, no apt-get).
"""

from __future__ import annotations

import pandas as pd
import pytest
from mlflow import MlflowClient
from mlflow_server import running_mlflow_server
from slurm_cluster import SlurmUnavailable, ensure_slurm_installed, running_slurm_cluster
from workflow_run import SMOKE, TABLE, check_one_finished_run_per_job, copy_project, scheduled_jobs, snakemake

pytestmark = [pytest.mark.slurm, pytest.mark.slow]

PROFILE = "workflow/profiles/slurm"


@pytest.fixture(scope="module")
def slurm_env(tmp_path_factory):
    try:
        seconds = ensure_slurm_installed()
    except SlurmUnavailable as reason:
        pytest.skip(str(reason))
    if seconds:
        print(f"installed slurm-wlm and munge in {seconds:.1f} s")
    with running_slurm_cluster(tmp_path_factory.mktemp("slurm")) as env:
        yield env


@pytest.fixture(scope="module")
def slurm_server(tmp_path_factory):
    """A server of its own: this module's runs must not mix with test_workflow's in one experiment."""
    with running_mlflow_server(tmp_path_factory.mktemp("mlflow-server-slurm")) as url:
        yield url


@pytest.fixture(scope="module")
def slurm_run(tmp_path_factory, slurm_env, slurm_server):
    project = copy_project(tmp_path_factory.mktemp("project-slurm"))
    result = snakemake(
        project,
        "--workflow-profile", PROFILE, TABLE, "--configfile", SMOKE,
        # The smoke jobs take seconds: check their status often, not every 20 s as the profile does.
        "--slurm-init-seconds-before-status-checks", "2",
        tracking_uri=slurm_server,
        env=slurm_env,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout[-5000:] + result.stderr[-5000:]
    return project, result


def test_every_job_went_through_slurm(slurm_run):
    """Every job but the tables and figures (the workflow's `localrules`, run beside Snakemake) went
    through sbatch."""
    project, result = slurm_run
    output = result.stdout + result.stderr
    jobs = scheduled_jobs(output)  # (rule, wildcards) of every job, from its printed command
    local = sum(n for (rule, _), n in jobs.items() if rule.startswith(("table_", "figure_")))
    submitted = output.count("has been submitted with SLURM jobid")
    assert local > 0 and submitted == sum(jobs.values()) - local > 0, (submitted, local, output[-3000:])
    assert f"{sum(jobs.values())} of {sum(jobs.values())} steps (100%) done" in output


def test_one_finished_run_per_slurm_job_in_the_server(slurm_run, slurm_server):
    project, result = slurm_run
    runs = check_one_finished_run_per_job(MlflowClient(slurm_server), project, result)
    assert {run.data.tags["config"] for run in runs} == {"smoke"}


def test_slurm_table_equals_local_table(slurm_run, smoke_run):
    """Every job is seeded and single-threaded, so SLURM and local runs give the same numbers."""
    slurm_table = pd.read_csv(slurm_run[0] / TABLE)
    local_table = pd.read_csv(smoke_run[0] / TABLE)
    pd.testing.assert_frame_equal(slurm_table, local_table, check_exact=True)
