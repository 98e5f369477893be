"""The smoke config through a real SLURM: Debian's slurm-wlm on this machine, the SLURM profile, an MLflow server.

A one-node cluster (slurmctld + slurmd on this host, ``slurm_cluster.py``) runs the jobs of the smoke
config as sbatch jobs with the profile in ``profiles/slurm``, logging to an ``mlflow server``
on 127.0.0.1 through ``MLFLOW_TRACKING_URI``. Checked: the same numbers as the local smoke run (every
evaluation file byte for byte, Table 5.1 and Table 6.1 row for row), and exactly one FINISHED run per
job under the workflow's parent run, which proves the tracking URI and the parent run id reached the
jobs through SLURM. Skips only where SLURM cannot be installed (no root, no apt-get).

The SLURM run takes the plain actor and a VAE latent actor (whose frozen decoder another sbatch job
trained) with the latent model it needs, and one solver: every stage's rule at least once, up to the
evaluations and Table 5.1. The figures and Table 6.1 are `localrules` (they run beside Snakemake,
not through sbatch); the other variants and solvers differ from these only in numbers the local run
checks. Each sbatch job costs a Snakemake start-up on top of its work, so the run is kept to the
fewest jobs that cover every rule.
"""

from __future__ import annotations

import filecmp

import pandas as pd
import pytest
import yaml
from mlflow import MlflowClient
from mlflow_server import running_mlflow_server
from slurm_cluster import SlurmUnavailable, ensure_slurm_installed, running_slurm_cluster
from workflow_run import SMOKE, TABLE, check_one_finished_run_per_job, copy_project, scheduled_jobs, snakemake

from ikrl import grid, tables
from ikrl.solvers import SOLVERS as SOLVER_REGISTRY

pytestmark = [pytest.mark.slurm, pytest.mark.slow]

PROFILE = "profiles/slurm"
SLURM_CONFIG = "config/smoke_slurm.yaml"
# The plain actor and one with a frozen model, the latent-model group it freezes, one solver.
VARIANTS = ("baseline", "latent_4")
LATENT_EXPERIMENTS = [{"kind": "vae", "loss": "distance", "n_joints": [2], "latent_dims": [4]}]
SOLVERS = ("ccd",)


def slurm_config(project) -> dict:
    """The smoke config cut to VARIANTS and SOLVERS (same name and settings, so the same paths and numbers)."""
    config = yaml.safe_load((project / SMOKE).read_text())
    config["sac"]["variants"] = list(VARIANTS)
    config["latent"]["experiments"] = LATENT_EXPERIMENTS
    assert set(SOLVERS) <= set(config["solvers"]["variants"]) <= set(SOLVER_REGISTRY)
    config["solvers"]["variants"] = list(SOLVERS)
    return config


def evaluation_files(config: dict) -> list[str]:
    results = f"results/{config['name']}/evaluation"
    policies = [f"{results}/{v}/N{n}_seed{s}.csv" for v, n, s in grid.sac_runs(config)]
    solvers = [f"{results}/{solver}/N{n}_seed0.csv" for solver in SOLVERS for n in config["solvers"]["n_joints"]]
    return policies + solvers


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
    config = slurm_config(project)
    (project / SLURM_CONFIG).write_text(yaml.safe_dump(config, sort_keys=False))
    targets = [*evaluation_files(config), "reports/smoke/table_5_1.csv"]
    result = snakemake(
        project,
        "--workflow-profile", PROFILE, *targets, "--configfile", SLURM_CONFIG,
        # The smoke jobs take seconds: check their status often, not every 20 s as the profile does.
        "--slurm-init-seconds-before-status-checks", "2",
        tracking_uri=slurm_server,
        env=slurm_env,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout[-5000:] + result.stderr[-5000:]
    return project, result, config


def test_every_job_went_through_slurm(slurm_run):
    """Every job but the tables and figures (the workflow's `localrules`, run beside Snakemake) went
    through sbatch, each SAC run and its evaluation as one sbatch job (the profile's job group), and
    every stage's rule ran."""
    _, result, _ = slurm_run
    output = result.stdout + result.stderr
    jobs = scheduled_jobs(output)  # (rule, wildcards) of every job, from its printed command
    local = sum(n for (rule, _), n in jobs.items() if rule.startswith(("table_", "figure_")))
    evaluations = sum(n for (rule, _), n in jobs.items() if rule == "evaluate_policy")
    submitted = output.count("has been submitted with SLURM jobid")
    assert output.count("Group job sac_run") == evaluations > 0
    assert local > 0 and submitted == sum(jobs.values()) - local - evaluations > 0, (submitted, output[-3000:])
    assert f"{sum(jobs.values())} of {sum(jobs.values())} steps (100%) done" in output
    rules = {rule for rule, _ in jobs}
    assert rules >= {"make_dataset", "train_latent", "table_5_1", "train_sac", "evaluate_policy", "evaluate_solver"}


def test_one_finished_run_per_slurm_job_in_the_server(slurm_run, slurm_server):
    project, result, _ = slurm_run
    runs = check_one_finished_run_per_job(MlflowClient(slurm_server), project, result)
    assert {run.data.tags["config"] for run in runs} == {"smoke"}


def test_slurm_numbers_equal_local_numbers(slurm_run, smoke_run):
    """Every job is seeded and single-threaded, so SLURM and local runs give the same numbers."""
    project, _, config = slurm_run
    local = smoke_run[0]
    files = evaluation_files(config)
    _, different, missing = filecmp.cmpfiles(project, local, files, shallow=False)
    assert not different and not missing, (different, missing)

    # so the local workflow's Table 6.1 has the rows these files give (through its CSV: to printing precision)
    runs = tables.read_evaluations(project / path for path in files)
    slurm_6_1 = tables.table_6_1(runs, config["name"], n_resamples=config["stats"]["n_resamples"])
    assert set(slurm_6_1["variant"]) == {*VARIANTS, *SOLVERS}
    local_6_1 = slurm_6_1[["variant", "n_joints"]].merge(pd.read_csv(local / TABLE), how="left")
    # (empty cells: a merge reads an empty thesis_within_seed_range as NaN, a plain read as None)
    pd.testing.assert_frame_equal(local_6_1.fillna(-1), slurm_6_1.fillna(-1), check_dtype=False)

    # and the same latent-model selection
    slurm_5_1 = pd.read_csv(project / "reports/smoke/table_5_1.csv")
    assert len(slurm_5_1) == len(LATENT_EXPERIMENTS)
    keys = ["kind", "loss", "n_joints", "latent_dim"]
    local_5_1 = slurm_5_1[keys].merge(pd.read_csv(local / "reports/smoke/table_5_1.csv"), how="left")
    pd.testing.assert_frame_equal(local_5_1[slurm_5_1.columns], slurm_5_1, check_exact=True)
