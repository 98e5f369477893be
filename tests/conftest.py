"""Session fixtures for the end-to-end tests: one MLflow server and the smoke runs they share.

Each full smoke run costs about a minute of both cores, so each is made once per session and
shared: ``smoke_run`` (8 parallel jobs against the server) and ``sqlite_smoke_run`` (8 parallel
jobs against the default SQLite store), which ``test_slurm.py`` also uses as the local reference.
"""

from __future__ import annotations

import pytest
from mlflow_server import running_mlflow_server
from workflow_run import SMOKE, TABLE, copy_project, snakemake

# More jobs than cores: the point is many processes writing to one store at once.
PARALLEL_JOBS = "8"


@pytest.fixture(scope="session")
def server(tmp_path_factory):
    with running_mlflow_server(tmp_path_factory.mktemp("mlflow-server")) as url:
        yield url


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory, server):
    """The smoke workflow run once with 8 parallel jobs, against the server."""
    project = copy_project(tmp_path_factory.mktemp("project"))
    result = snakemake(project, "--cores", PARALLEL_JOBS, TABLE, "--configfile", SMOKE, tracking_uri=server)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    return project, result


@pytest.fixture(scope="session")
def sqlite_smoke_run(tmp_path_factory):
    """The smoke workflow run once with 8 parallel jobs, against the default store (the project's mlflow.db)."""
    project = copy_project(tmp_path_factory.mktemp("project-sqlite"))
    result = snakemake(project, "--cores", PARALLEL_JOBS, TABLE, "--configfile", SMOKE)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    return project, result
