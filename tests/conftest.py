"""Session fixtures for the end-to-end tests: one MLflow server and the smoke runs they share.

Each full smoke run costs about a minute of both cores, so each is made once per session and
shared: ``smoke_run`` (8 parallel jobs against the server; ``test_slurm.py``'s local reference too, from
another pytest-xdist worker) and ``sqlite_smoke_run`` (8 parallel jobs of its short-job stages against the
default SQLite store).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import subprocess
from pathlib import Path

import pytest
import yaml
from mlflow_server import running_mlflow_server
from workflow_run import PROJECT, PUBLISH, SMOKE, TABLE, copy_project, snakemake

# More jobs than cores: the point is many processes writing to one store at once.
PARALLEL_JOBS = "8"


# The tests that share the session's smoke run: one pytest-xdist worker runs them. test_slurm.py is a group of
# its own, on another worker beside them (its SLURM run takes as long as the smoke run), and reads the smoke run
# that worker made (``smoke_run``). Every other file is a group of its own (its module fixtures are made once too).
SLURM_TESTS = "test_slurm.py"


def _xdist_group(item) -> str:
    if item.path.name == SLURM_TESTS:
        return SLURM_TESTS
    return "smoke_run" if "smoke_run" in item.fixturenames else item.path.name


def pytest_addoption(parser):
    parser.addoption(
        "--learning-seed-offset", type=int, default=0,
        help="add this to every learning test's seeds (marker 'learning'; tools/learning_margins.py "
        "measures their margins on other seeds)",
    )  # fmt: skip


@pytest.fixture
def learning_seeds(request, record_property):
    """``learning_seeds(0, 1)``: a learning test's seeds (shifted by --learning-seed-offset). Its measured
    value goes to ``record_property("measured", ...)``, its bound to ``"bound"`` (in the JUnit XML)."""
    offset = request.config.getoption("--learning-seed-offset")
    record_property("seed_offset", offset)
    return lambda *seeds: [seed + offset for seed in seeds]


def pytest_collection_modifyitems(config, items):
    """Groups for `pytest -n N --dist loadgroup --no-loadscope-reorder` (`make test`): a worker takes
    whole groups in collection order, so the longest go first (no worker left with a long group at
    the end while the others idle): the smoke run's, then the groups that hold a slow test, then the rest."""
    slow = {_xdist_group(item) for item in items if item.get_closest_marker("slow")}
    for item in items:
        item.add_marker(pytest.mark.xdist_group(_xdist_group(item)))
        if item.get_closest_marker("learning"):  # a learning test is numerically sensitive too
            item.add_marker(pytest.mark.numerics)
    rank = {**{group: 2 for group in slow}, "smoke_run": 0, SLURM_TESTS: 1}
    items.sort(key=lambda item: rank.get(_xdist_group(item), 3))  # stable: file order within a rank


@pytest.fixture(scope="session")
def server(tmp_path_factory):
    with running_mlflow_server(tmp_path_factory.mktemp("mlflow-server")) as url:
        yield url


@contextlib.contextmanager
def _locked(path: Path):
    with path.open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


@pytest.fixture(scope="session")
def smoke_run(request, tmp_path_factory, worker_id):
    """The smoke workflow run once with 8 parallel jobs, against the server, and its results archive.

    Once per ``make test``, not per pytest-xdist worker: the first worker to ask runs it (its ``server``), the
    others wait for it and read its project (the pattern of pytest-xdist's docs, a lock beside the workers'
    temporary folders). Only test_slurm.py asks from another worker, and it only reads files; it asks after its
    own SLURM run, long after the smoke run's worker began it (a test that also reads ``server`` must run on that
    worker: in the smoke run's group)."""

    def run() -> tuple[Path, subprocess.CompletedProcess]:
        server = request.getfixturevalue("server")
        project = copy_project(tmp_path_factory.mktemp("project"))
        result = snakemake(
            project, "--cores", PARALLEL_JOBS, TABLE, PUBLISH, "--configfile", SMOKE, tracking_uri=server
        )
        assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
        return project, result

    if worker_id == "master":
        return run()
    shared = tmp_path_factory.getbasetemp().parent / "smoke_run.json"
    with _locked(shared.with_suffix(".lock")):
        if shared.is_file():  # made by another worker (one that failed to make it wrote nothing)
            made = json.loads(shared.read_text())
            return Path(made["project"]), subprocess.CompletedProcess(made["args"], 0, made["stdout"], made["stderr"])
        project, result = run()
        made = {"project": str(project), "args": result.args, "stdout": result.stdout, "stderr": result.stderr}
        shared.write_text(json.dumps(made))
        return project, result


# The SQLite run covers the latent stage (datasets, 2 latent-model jobs of 2 seeds each with a nested run per seed,
# Table 5.1) and the solvers' jobs (3 evaluations, the grid, the runtime), 8 jobs at a time: the datasets and the
# solvers' 7 jobs start together, then the latent models (10 jobs, 14 runs), without paying for a second full smoke
# run (the full run against the server above is the reference for every other check): many writers at once per
# CPU-second, each job writing its own run and the latent jobs their seeds' runs.
def _sqlite_targets() -> tuple[str, ...]:
    """Table 5.1 and the solvers' outputs of the smoke config, as ``ikrl.paths`` names them."""
    from ikrl.paths import ReportFiles, ResultFiles

    config = yaml.safe_load((PROJECT / SMOKE).read_text())
    files, solvers, ns = ResultFiles(config["name"]), config["solvers"]["variants"], config["solvers"]["n_joints"]
    return (
        ReportFiles(config["name"]).table_5_1,
        *(files.evaluation(solver, n, 0) for solver in solvers for n in ns),
        *(files.solver_grid("ccd", n) for n in ns),
        files.ccd_runtime(),
    )


@pytest.fixture(scope="session")
def sqlite_smoke_run(tmp_path_factory):
    """Part of the smoke workflow with 8 parallel jobs, against the default store (the project's mlflow.db)."""
    project = copy_project(tmp_path_factory.mktemp("project-sqlite"))
    result = snakemake(project, "--cores", PARALLEL_JOBS, *_sqlite_targets(), "--configfile", SMOKE)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    return project, result
