"""The config's ``kernels`` setting: ``pinned`` runs every job with MKL's one code path (``ikrl.kernels``)."""

from __future__ import annotations

import pytest
import yaml
from mlflow import MlflowClient
from workflow_run import SMOKE, copy_project, job_runs, snakemake

from ikrl import kernels
from ikrl.tracking import KERNELS_TAG

DATASET = "results/smoke/datasets/target_gaussian_position/N2_seed0.npz"


def test_pinned_sets_mkl_compatible_and_default_leaves_the_environment():
    environ = {"OTHER": "1"}
    assert kernels.apply("default", environ) == {} and environ == {"OTHER": "1"}
    assert kernels.describe(environ) == "default"
    assert kernels.apply("pinned", environ) == {"MKL_CBWR": "COMPATIBLE"}
    assert environ == {"OTHER": "1", "MKL_CBWR": "COMPATIBLE"}
    assert kernels.describe(environ) == "MKL_CBWR=COMPATIBLE"
    assert kernels.apply("pinned", environ) == {"MKL_CBWR": "COMPATIBLE"}  # already pinned: fine
    assert kernels.describe({"ATEN_CPU_CAPABILITY": "avx2", "MKL_CBWR": "AVX2"}) == (
        "ATEN_CPU_CAPABILITY=avx2 MKL_CBWR=AVX2"
    )


@pytest.mark.parametrize(
    ("setting", "environ", "message"),
    [
        ("pinned", {"MKL_CBWR": "AVX2"}, "kernels: pinned sets MKL_CBWR=COMPATIBLE, but the environment has MKL_CBWR=AVX2"),
        ("fast", {}, "kernels must be one of default, pinned, got 'fast'"),
    ],
)  # fmt: skip
def test_a_contradicting_environment_or_an_unknown_setting_is_refused(setting, environ, message):
    before = dict(environ)
    with pytest.raises(ValueError, match=message):
        kernels.apply(setting, environ)
    assert environ == before


def pinned_project(tmp_path):
    project = copy_project(tmp_path / "project")
    config = yaml.safe_load((project / SMOKE).read_text())
    config["kernels"] = "pinned"
    (project / "config/pinned.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    return project


def test_a_pinned_config_runs_its_jobs_under_mkl_compatible_and_their_runs_say_so(tmp_path):
    project = pinned_project(tmp_path)
    result = snakemake(project, "--cores", "1", DATASET, "--configfile", "config/pinned.yaml")
    assert result.returncode == 0, result.stderr[-3000:]
    (run,) = job_runs(MlflowClient(f"sqlite:///{project / 'mlflow.db'}"))
    assert run.data.tags["snakemake.rule"] == "make_dataset"
    assert run.data.tags[KERNELS_TAG] == "MKL_CBWR=COMPATIBLE"


def test_a_pinned_config_under_another_mkl_setting_fails_before_any_job(tmp_path):
    import os

    project = pinned_project(tmp_path)
    env = {**os.environ, "MKL_CBWR": "AVX2"}
    result = snakemake(project, "-n", DATASET, "--configfile", "config/pinned.yaml", env=env)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1] == (
        "config error: kernels: pinned sets MKL_CBWR=COMPATIBLE, but the environment has MKL_CBWR=AVX2: "
        "unset it or drop the config's kernels key"
    )
