"""Tests of ikrl.tracking against a temporary SQLite store and a real mlflow server."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from mlflow import MlflowClient
from mlflow_server import running_mlflow_server
from workflow_run import SMOKE, TABLE, WORKFLOW_FILES, copy_project, snakemake

from ikrl import process, tracking
from ikrl.tracking import (
    JobKilled,
    TrackingNotInitialized,
    TrackingServerUnreachable,
    end_parent_run,
    flatten_params,
    git_commit,
    init_tracking,
    job_run,
    resolve_tracking_uri,
    start_parent_run,
    store,
)

EXP = "unit-config"


@pytest.fixture
def empty_project(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A project root without a store; the default (SQLite) store applies."""
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    return tmp_path


SCHEMA_EXP = "schema-only"


@pytest.fixture(scope="module")
def fresh_init(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """init_tracking on an empty project root: (root, experiment id).

    MLflow's schema migrations take seconds, so they run once, here; other
    tests copy the resulting mlflow.db (schema plus an unrelated experiment).
    """
    root = tmp_path_factory.mktemp("fresh")
    with pytest.MonkeyPatch.context() as mp:
        mp.delenv("MLFLOW_TRACKING_URI", raising=False)
        exp_id = init_tracking(SCHEMA_EXP, root, tags={"config": "unit"})
    return root, exp_id


@pytest.fixture(scope="module")
def schema_db(fresh_init: tuple[Path, str]) -> Path:
    return fresh_init[0] / "mlflow.db"


@pytest.fixture
def project(empty_project: Path, schema_db: Path) -> Path:
    """A project root whose store has the schema but not yet the experiment."""
    shutil.copyfile(schema_db, empty_project / "mlflow.db")
    return empty_project


def client_for(root: Path) -> MlflowClient:
    return MlflowClient(resolve_tracking_uri(root))


def child_env(tracking_uri: str | None = None) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "MLFLOW_TRACKING_URI"}
    if tracking_uri:
        env["MLFLOW_TRACKING_URI"] = tracking_uri
    return env


# ------------------------------------------------------------------ the package

ROOT = Path(__file__).resolve().parents[1]


def test_the_package_s_modules_use_only_those_below_them_and_import_mlflow_late():
    """store <- runs <- workflow: each module imports only those before it, and none imports mlflow at its top
    (the training loops import the run protocol; a command run by hand never opens the store)."""
    import ast

    layers = ["store", "runs", "workflow"]
    for i, name in enumerate(layers):
        tree = ast.parse((ROOT / f"src/ikrl/tracking/{name}.py").read_text())
        imported: set[str] = set()
        for node in tree.body:  # the module's top level: what importing it runs
            if isinstance(node, ast.Import):
                imported |= {alias.name for alias in node.names}
            elif isinstance(node, ast.ImportFrom):
                imported |= {node.module, *(f"{node.module}.{alias.name}" for alias in node.names)}
        used = {module.split(".")[2] for module in imported if module.startswith("ikrl.tracking.")}
        assert used <= set(layers[:i]), (name, used)
        assert not any(module.split(".")[0] == "mlflow" for module in imported), name
    code = "import sys, ikrl.tracking, ikrl.sac.train, ikrl.latent.train; print('mlflow' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout == "False\n"


def test_job_runs_and_no_tracking_are_runs_and_buffered_metrics_a_metrics_logger():
    """One protocol for what the training loops and the commands log to (ikrl.tracking.Run, MetricsLogger)."""
    import inspect

    def methods(protocol):
        return {name for name, _ in inspect.getmembers(protocol, inspect.isfunction) if not name.startswith("_")}

    assert methods(tracking.Run) >= methods(tracking.MetricsLogger) == {"log_metrics"}
    for implementation in (tracking.JobRun, tracking.NoTracking):
        assert methods(tracking.Run) <= methods(implementation), implementation
        for name in methods(tracking.Run):
            expected = inspect.signature(getattr(tracking.Run, name)).parameters
            assert list(inspect.signature(getattr(implementation, name)).parameters) == list(expected), name
    assert methods(tracking.MetricsLogger) <= methods(tracking.BufferedMetrics)
    from ikrl.latent.train import MetricsLogger as latent_logger
    from ikrl.sac.train import MetricsLogger as sac_logger

    assert sac_logger is latent_logger is tracking.MetricsLogger


# ------------------------------------------------------------------ helpers, URIs


def test_default_uri_is_absolute_sqlite_in_project(empty_project: Path, monkeypatch):
    project = empty_project
    monkeypatch.chdir(project)
    assert resolve_tracking_uri(".") == f"sqlite:///{project.resolve()}/mlflow.db"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", "http://127.0.0.1:5999")
    assert resolve_tracking_uri(project) == "http://127.0.0.1:5999"


def test_flatten_params_dots_and_truncates():
    flat = flatten_params(
        {"agent": {"lr": 1e-3, "net": {"hidden": [64, 64]}}, "seed": 3, "empty": {}, "long": "x" * 7000}
    )
    assert flat["agent.lr"] == "0.001"
    assert flat["agent.net.hidden"] == "[64, 64]"
    assert flat["seed"] == "3"
    assert flat["empty"] == "{}"
    assert len(flat["long"]) == 6000 and flat["long"].endswith("...")


def test_git_commit(tmp_path: Path):
    assert git_commit(tmp_path) == "unknown"
    git = ["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    (tmp_path / "a.txt").write_text("1")
    subprocess.run([*git, "add", "a.txt"], check=True)
    subprocess.run([*git, "commit", "-q", "-m", "c"], check=True)
    head = subprocess.run([*git, "rev-parse", "HEAD"], check=True, capture_output=True, text=True).stdout.strip()
    (tmp_path / "untracked.db").write_text("outputs do not count")
    assert git_commit(tmp_path) == head
    (tmp_path / "a.txt").write_text("2")
    assert git_commit(tmp_path) == f"{head}-dirty"


def test_git_commit_leaves_out_what_the_job_replaces(tmp_path: Path):
    """A committed results archive that `publish` is replacing (Snakemake deletes a directory() output before its
    job runs) does not make the code dirty; any other change still does."""
    git = ["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    (tmp_path / "archive").mkdir()
    (tmp_path / "archive" / "table.csv").write_text("1")
    (tmp_path / "code.py").write_text("1")
    subprocess.run([*git, "add", "."], check=True)
    subprocess.run([*git, "commit", "-q", "-m", "c"], check=True)
    head = subprocess.run([*git, "rev-parse", "HEAD"], check=True, capture_output=True, text=True).stdout.strip()
    (tmp_path / "archive" / "table.csv").unlink()
    assert git_commit(tmp_path) == f"{head}-dirty"
    assert git_commit(tmp_path, exclude="archive") == head
    assert git_commit(tmp_path, exclude=tmp_path / "archive") == head
    # an output outside the project (ikrl publish-progress --out /elsewhere): nothing of it is tracked here
    assert git_commit(tmp_path, exclude=tmp_path.parent / "elsewhere") == f"{head}-dirty"
    (tmp_path / "code.py").write_text("2")
    assert git_commit(tmp_path, exclude="archive") == f"{head}-dirty"


# -------------------------------------------------------------------- init, runs


def test_init_creates_db_and_is_idempotent(fresh_init, monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    project, exp_id = fresh_init
    assert (project / "mlflow.db").is_file()
    assert init_tracking(SCHEMA_EXP, project) == exp_id
    exp = client_for(project).get_experiment(exp_id)
    assert exp.name == SCHEMA_EXP and exp.tags["config"] == "unit"
    assert exp.artifact_location == (project.resolve() / "mlartifacts" / SCHEMA_EXP).as_uri()


@pytest.mark.slow
def test_inits_at_once_on_a_fresh_project_all_succeed(empty_project: Path):
    """Two workflows started together on a fresh clone both run init: one migrates the new SQLite
    file, the others wait for it (unlocked, the others failed in MLflow's schema migration)."""
    code = "import sys; from ikrl.tracking import init_tracking; print(init_tracking('race', sys.argv[1]))"
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", code, str(empty_project)],
            env=child_env(),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(3)
    ]
    outputs = [proc.communicate(timeout=120) for proc in procs]
    assert [proc.returncode for proc in procs] == [0, 0, 0], [err[-2000:] for _, err in outputs]
    assert len({out.strip() for out, _ in outputs}) == 1  # one experiment, the same id for all
    assert client_for(empty_project).get_experiment_by_name("race") is not None


def test_job_run_records_tags_params_metrics_artifacts(project: Path):
    init_tracking(EXP, project)
    parent_id = start_parent_run(EXP, project, "workflow", tags={"config": "unit"})
    artifact = project / "result.json"
    artifact.write_text('{"ok": true}')

    with job_run(
        EXP,
        project,
        "train-seed0",
        tags={"snakemake.rule": "train", "wildcard.seed": 0},
        params={"agent": {"lr": 0.01, "gamma": 0.99}, "seed": 0},
        parent_run_id=parent_id,
    ) as run:
        run.log_metrics({"return": 1.5, "success": 0.25}, step=3)
        run.log_metric_series("loss", [1.0 / (i + 1) for i in range(1500)])
        run.set_tag("phase", "done")
        run.log_artifact(artifact)
    end_parent_run(parent_id, "FINISHED", project)

    client = client_for(project)
    got = client.get_run(run.run_id)
    assert got.info.status == "FINISHED"
    assert got.info.run_name == "train-seed0"
    assert got.data.tags["snakemake.rule"] == "train"
    assert got.data.tags["wildcard.seed"] == "0"
    assert got.data.tags["phase"] == "done"
    assert got.data.tags["mlflow.parentRunId"] == parent_id
    assert got.data.params == {"agent.lr": "0.01", "agent.gamma": "0.99", "seed": "0"}
    assert got.data.metrics["return"] == 1.5
    history = client.get_metric_history(run.run_id, "loss")
    assert sorted(m.step for m in history) == list(range(1500))
    assert min(history, key=lambda m: m.step).value == 1.0

    # The artifact is stored under the project, not under the cwd's ./mlruns.
    stored = list((project / "mlartifacts").rglob("result.json"))
    assert len(stored) == 1 and run.run_id in str(stored[0])
    assert [a.path for a in client.list_artifacts(run.run_id)] == ["result.json"]

    parent = client.get_run(parent_id)
    assert parent.info.status == "FINISHED"
    children = client.search_runs([parent.info.experiment_id], f"tags.`mlflow.parentRunId` = '{parent_id}'")
    assert [c.info.run_id for c in children] == [run.run_id]


def test_exception_ends_run_failed_and_propagates(project: Path):
    init_tracking(EXP, project)
    with pytest.raises(ValueError, match="diverged"):
        with job_run(EXP, project, "bad", tags={}, params={}) as run:
            run.log_metrics({"loss": 1.0})
            raise ValueError("loss diverged")
    got = client_for(project).get_run(run.run_id)
    assert got.info.status == "FAILED"
    assert got.data.tags["error"] == "ValueError: loss diverged"

    # sys.exit inside a job: code 0 is a normal end, any other code a failure.
    for code, status in [(0, "FINISHED"), (3, "FAILED")]:
        with pytest.raises(SystemExit):
            with job_run(EXP, project, f"exit{code}", tags={}, params={}) as run:
                sys.exit(code)
        assert client_for(project).get_run(run.run_id).info.status == status


def test_job_without_init_fails_clearly(empty_project: Path, schema_db: Path):
    project = empty_project
    with pytest.raises(TrackingNotInitialized, match="init_tracking"):
        with job_run(EXP, project, "orphan", tags={}, params={}):
            pass
    # A job must never create the store itself.
    assert not (project / "mlflow.db").exists()

    shutil.copyfile(schema_db, project / "mlflow.db")  # initialised, but not for EXP
    with pytest.raises(TrackingNotInitialized, match=EXP):
        with job_run(EXP, project, "orphan", tags={}, params={}):
            pass
    with pytest.raises(TrackingNotInitialized):
        start_parent_run(EXP, project, "workflow", tags={})


def test_sigterm_handler_is_restored(project: Path):
    init_tracking(EXP, project)
    before = signal.getsignal(signal.SIGTERM)
    with job_run(EXP, project, "quick", tags={}, params={}):
        assert signal.getsignal(signal.SIGTERM) is not before
    assert signal.getsignal(signal.SIGTERM) is before
    assert issubclass(JobKilled, SystemExit) and JobKilled().code == 143


def test_sigterm_while_a_finished_run_closes_exits_0(project: Path, monkeypatch):
    """The job's outputs are written when its run is being closed: a SIGTERM then must not fail the job
    (Snakemake would delete its outputs beside a FINISHED run); the process ends with exit code 0."""
    from mlflow import MlflowClient

    init_tracking(EXP, project)
    close = MlflowClient.set_terminated

    def signalled_close(self, run_id, *args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)  # the guard only takes note while the run closes
        return close(self, run_id, *args, **kwargs)

    monkeypatch.setattr(MlflowClient, "set_terminated", signalled_close)
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(SystemExit) as exited:
        with job_run(EXP, project, "done", tags={}, params={}) as run:
            run_id = run.run_id
    assert exited.value.code == 0
    assert signal.getsignal(signal.SIGTERM) is before
    monkeypatch.undo()
    assert client_for(project).get_run(run_id).info.status == "FINISHED"


SIGTERM_CHILD = textwrap.dedent("""
    import sys, time
    from ikrl.tracking import job_run
    with job_run("unit-config", sys.argv[1], "victim", tags={}, params={}) as run:
        print("RUN_ID=" + run.run_id, flush=True)
        while True:
            run.log_metrics({"t": time.time()})
            time.sleep(0.05)
""")


def test_sigterm_ends_run_killed(project: Path):
    init_tracking(EXP, project)
    proc = subprocess.Popen(
        [sys.executable, "-c", SIGTERM_CHILD, str(project)],
        env=child_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        assert line.startswith("RUN_ID="), proc.stderr.read()
        time.sleep(0.3)  # let it log a few metrics first
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)  # what it records, not how fast: a loaded host is slow to write
    finally:
        proc.kill()
    assert proc.returncode == 128 + signal.SIGTERM, err
    got = client_for(project).get_run(line.strip().removeprefix("RUN_ID="))
    assert got.info.status == "KILLED"
    assert got.data.tags["error"] == "JobKilled: received SIGTERM"


# ------------------------------------------------------------------- concurrency

# One launcher imports mlflow once and forks the writers (before any database
# connection exists, so each child opens its own, like separate Snakemake jobs):
# six cold Python starts would cost ~20 s of CPU on two cores.
CONCURRENT_JOBS = textwrap.dedent("""
    import os, pathlib, sys, time, traceback
    import mlflow.store.tracking.sqlalchemy_store  # warm the slow import before forking
    from ikrl.tracking import job_run
    root, n = pathlib.Path(sys.argv[1]), int(sys.argv[2])
    pids = []
    for i in range(n):
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                while not (root / "go").exists():  # start all writers at once
                    time.sleep(0.005)
                with job_run("unit-config", root, f"job{i}", tags={"i": i},
                             params={"i": i}) as run:
                    for step in range(50):
                        run.log_metrics({"loss": 1.0 / (step + 1)}, step=step)
                    out = root / f"out{i}.txt"
                    out.write_text(str(i))
                    run.log_artifact(out)
                code = 0
            except BaseException:
                traceback.print_exc()
            finally:
                os._exit(code)
        pids.append(pid)
    (root / "go").touch()
    codes = [os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]) for pid in pids]
    print(codes)
    sys.exit(any(codes))
""")


def test_concurrent_jobs_share_sqlite_store(project: Path):
    n = 6
    init_tracking(EXP, project)
    proc = subprocess.run(
        [sys.executable, "-c", CONCURRENT_JOBS, str(project), str(n)],
        env=child_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr

    client = client_for(project)
    runs = client.search_runs([client.get_experiment_by_name(EXP).experiment_id])
    assert sorted(r.info.run_name for r in runs) == sorted(f"job{i}" for i in range(n))
    assert all(r.info.status == "FINISHED" for r in runs)
    for r in runs:
        assert len(client.get_metric_history(r.info.run_id, "loss")) == 50
        assert [a.path for a in client.list_artifacts(r.info.run_id)] == [f"out{r.data.params['i']}.txt"]


def test_retry_rides_out_locked_database(monkeypatch):
    from mlflow.exceptions import MlflowException

    monkeypatch.setattr(store, "_RETRY_BASE_DELAY", 0.001)
    calls = []

    def flaky():
        calls.append(1)
        if len(calls) < 3:
            raise MlflowException("(sqlite3.OperationalError) database is locked")
        return "ok"

    assert store.retry(flaky) == "ok" and len(calls) == 3

    def broken():
        raise MlflowException("no such table: runs")

    with pytest.raises(MlflowException, match="no such table"):
        store.retry(broken)


def test_a_job_opening_the_store_while_another_holds_its_lock_waits_for_it(project: Path, monkeypatch):
    """The store's constructor reads the schema outside MLflow's sessions (SQLite's default 5 s busy
    timeout, then sqlalchemy's OperationalError, not an MlflowException): a job that opened the store
    while another process wrote for longer used to fail at once (seen with six workflows on one store)."""
    import sqlite3
    import threading

    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    holder = sqlite3.connect(project / "mlflow.db", isolation_level=None, check_same_thread=False)
    holder.execute("BEGIN EXCLUSIVE")
    release = threading.Timer(6.0, holder.rollback)  # past the 5 s that one attempt waits
    release.start()
    try:
        start = time.monotonic()
        client = store.open_client(project)
        waited = time.monotonic() - start
    finally:
        release.cancel()
        release.join()
        if holder.in_transaction:
            holder.rollback()
        holder.close()
    assert waited >= 5.0  # it did meet the lock
    assert client.search_experiments()  # and the store it opened works


# ------------------------------------------------------------------ mlflow server


@pytest.fixture(scope="module")
def mlflow_server(tmp_path_factory: pytest.TempPathFactory, schema_db: Path):
    server_dir = tmp_path_factory.mktemp("mlflow_server")
    with running_mlflow_server(server_dir, schema_db=schema_db) as url:
        yield url, server_dir


@pytest.mark.slow  # starts a real `mlflow server`: `pytest -m "not slow"` stays free of servers
def test_same_api_against_mlflow_server(mlflow_server, tmp_path: Path, monkeypatch):
    url, server_dir = mlflow_server
    monkeypatch.setenv("MLFLOW_TRACKING_URI", url)
    exp_id = init_tracking(EXP, tmp_path)
    assert init_tracking(EXP, tmp_path) == exp_id
    parent_id = start_parent_run(EXP, tmp_path, "workflow", tags={"config": "unit"})
    artifact = tmp_path / "curve.csv"
    artifact.write_text("step,loss\n0,1.0\n")

    with job_run(
        EXP,
        tmp_path,
        "train",
        tags={"snakemake.rule": "train"},
        params={"agent": {"lr": 0.01}},
        parent_run_id=parent_id,
    ) as run:
        run.log_metric_series("loss", [float(i) for i in range(1500)])
        run.log_artifact(artifact)
    with pytest.raises(RuntimeError):
        with job_run(EXP, tmp_path, "crash", tags={}, params={}) as bad:
            raise RuntimeError("boom")
    end_parent_run(parent_id, "failed", tmp_path)

    client = MlflowClient(url)
    got = client.get_run(run.run_id)
    assert got.info.status == "FINISHED"
    assert got.data.params == {"agent.lr": "0.01"}
    assert got.data.tags["mlflow.parentRunId"] == parent_id
    assert len(client.get_metric_history(run.run_id, "loss")) == 1500
    assert client.get_run(bad.run_id).info.status == "FAILED"
    assert client.get_run(parent_id).info.status == "FAILED"
    # Artifacts went through the server's proxy into its destination; nothing
    # was written into the project.
    assert list((server_dir / "artifacts").rglob("curve.csv"))
    assert not (tmp_path / "mlflow.db").exists() and not (tmp_path / "mlartifacts").exists()

    with pytest.raises(TrackingNotInitialized):
        with job_run("never-initialised", tmp_path, "x", tags={}, params={}):
            pass


def test_child_runs_nest_under_the_job_run_and_end_with_it(project: Path):
    """A population job's seed runs: nested under the job's run, with its tags, FINISHED or FAILED."""
    init_tracking(EXP, project)
    with pytest.raises(RuntimeError, match="seed 1 broke"):
        with job_run(EXP, project, "train_sac-seeds=0-1", tags={"snakemake.rule": "train_sac"}) as run:
            with run.child("train_sac-seeds=0-1-seed=0", tags={"wildcard.seed": 0}) as first:
                first.log_metrics({"return": 2.0}, step=1)
            with run.child("train_sac-seeds=0-1-seed=1", tags={"wildcard.seed": 1}):
                raise RuntimeError("seed 1 broke")
    client = client_for(project)
    runs = {r.info.run_name: r for r in client.search_runs([run.experiment_id])}
    ok, broken = runs["train_sac-seeds=0-1-seed=0"], runs["train_sac-seeds=0-1-seed=1"]
    for child in (ok, broken):
        assert child.data.tags["mlflow.parentRunId"] == run.run_id
        assert child.data.tags["snakemake.rule"] == "train_sac"  # inherited from the job's run
    assert ok.info.status == "FINISHED" and ok.data.metrics["return"] == 2.0
    assert broken.info.status == "FAILED" and "seed 1 broke" in broken.data.tags["error"]
    assert runs["train_sac-seeds=0-1"].info.status == "FAILED"


# ------------------------------------------------------- runs a SIGKILLed attempt left RUNNING


def exited_process() -> tuple[str, str]:
    """(pid, start time) of a process that has exited: what a SIGKILLed job's run is tagged with."""
    proc = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"], stdin=subprocess.PIPE)
    started = process.start_time(proc.pid) or ""
    proc.communicate(b"")
    return str(proc.pid), started


JOB = {"rule": "train_sac", "wildcards": {"variant": "baseline", "N": "2", "seeds": "0-1"}}


def job_description(experiment: str, **job) -> str:
    return json.dumps({"experiment": experiment, "config_name": "unit", **JOB, **job}, sort_keys=True)


def left_running(client: MlflowClient, exp_id: str, pid: str, started: str, *, host: str | None = None,
                 rule: str = "train_sac", child_seeds: tuple[int, ...] = (), parent: str | None = None,
                 **wildcards: str) -> list[str]:  # fmt: skip
    """A RUNNING job run (and one nested run per seed) tagged as the workflow tags them, for process ``pid``."""
    tags = {
        "snakemake.rule": rule,
        **{f"wildcard.{key}": value for key, value in {**JOB["wildcards"], **wildcards}.items()},
        process.HOST_TAG: host or process.hostname(),
        process.PID_TAG: pid,
        process.START_TAG: started,
    }
    if parent:
        tags[tracking.PARENT_RUN_ID_TAG] = parent
    job = client.create_run(exp_id, run_name=rule, tags=tags).info.run_id
    children = [
        client.create_run(exp_id, run_name=f"{rule}-seed={seed}",
                          tags={**tags, "wildcard.seed": str(seed), tracking.PARENT_RUN_ID_TAG: job}).info.run_id
        for seed in child_seeds
    ]  # fmt: skip
    return [job, *children]


def test_a_job_marks_failed_the_runs_its_killed_attempt_left_running(project: Path, monkeypatch, capsys):
    """Only the same job's runs (rule, wildcards) whose process is gone on this host; one line on stderr."""
    monkeypatch.delenv(tracking.PARENT_RUN_ENV, raising=False)
    exp_id = init_tracking(EXP, project)
    client = client_for(project)
    dead, started = exited_process()
    workflow = start_parent_run(EXP, project, "workflow")
    gone = left_running(client, exp_id, dead, started, child_seeds=(0, 1), parent=workflow)
    stay = [
        *left_running(client, exp_id, dead, started, N="3", child_seeds=(0,)),  # other wildcards
        *left_running(client, exp_id, dead, started, rule="train_latent"),  # another rule
        *left_running(client, exp_id, dead, started, host="elsewhere"),  # another host
        *left_running(client, exp_id, str(os.getpid()), process.start_time(os.getpid()) or ""),  # alive
        workflow,  # the workflow's parent run: not the job's
    ]
    (finished,) = left_running(client, exp_id, dead, started)
    client.set_terminated(finished, "FINISHED")

    capsys.readouterr()
    with tracking.workflow_job_run(job_description(EXP), project, {"seed": 0}) as run:
        assert client.get_run(gone[0]).info.status == "FAILED"  # before the job's own run works
    err = capsys.readouterr().err
    label = "train_sac N=2 seeds=0-1 variant=baseline"
    assert err == f"ikrl: marked FAILED 3 runs of {label} left RUNNING by process {dead} (gone)\n"
    for run_id in gone:
        got = client.get_run(run_id)
        assert got.info.status == "FAILED" and got.info.end_time
        assert f"process {dead} on {process.hostname()} is gone" in got.data.tags["error"]
    assert [client.get_run(run_id).info.status for run_id in stay] == ["RUNNING"] * len(stay)
    assert client.get_run(finished).info.status == "FINISHED"
    assert client.get_run(run.run_id).info.status == "FINISHED"

    # Nothing left to mark: the next attempt says nothing. A wildcard MLflow's filter cannot quote still matches.
    with tracking.workflow_job_run(job_description(EXP), project, {}):
        pass
    odd = {"variant": "it's \\ odd", "N": "2", "seeds": "0-1"}
    (quoted,) = left_running(client, exp_id, dead, started, **odd)
    with tracking.workflow_job_run(job_description(EXP, wildcards=odd), project, {}):
        pass
    assert capsys.readouterr().err.count("ikrl: marked FAILED 1 run of ") == 1
    assert client.get_run(quoted).info.status == "FAILED"
    assert [client.get_run(run_id).info.status for run_id in stay] == ["RUNNING"] * len(stay)


@pytest.mark.slow  # a real `mlflow server`
def test_a_job_marks_its_killed_attempts_runs_failed_through_a_server(mlflow_server, tmp_path, monkeypatch, capsys):
    url, _ = mlflow_server
    monkeypatch.setenv("MLFLOW_TRACKING_URI", url)
    monkeypatch.delenv(tracking.PARENT_RUN_ENV, raising=False)
    experiment = "killed-attempts"
    exp_id = init_tracking(experiment, tmp_path)
    client = MlflowClient(url)
    dead, started = exited_process()
    gone = left_running(client, exp_id, dead, started, child_seeds=(0,))
    (other,) = left_running(client, exp_id, dead, started, N="3")
    capsys.readouterr()
    with tracking.workflow_job_run(job_description(experiment), tmp_path, {}):
        pass
    assert "ikrl: marked FAILED 2 runs of train_sac N=2" in capsys.readouterr().err
    assert [client.get_run(run_id).info.status for run_id in gone] == ["FAILED", "FAILED"]
    assert client.get_run(other).info.status == "RUNNING"


# ------------------------------------------------------- a server that does not answer
# MLflow's own HTTP client retries such a server for minutes; the probe in tracking.store.open_client
# must fail within 30 s, in one line naming the URI, and let SIGTERM through.


def closed_port_uri() -> str:
    """An http URI of a port on 127.0.0.1 that nothing listens on."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    return f"http://127.0.0.1:{port}"


def assert_one_line_naming(message: str, uri: str) -> None:
    assert f"MLflow tracking server {uri} does not answer" in message
    assert "MLFLOW_TRACKING_URI" in message and "\n" not in message.strip()


def test_job_run_fails_fast_when_server_does_not_answer(tmp_path: Path, monkeypatch):
    uri = closed_port_uri()
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    start = time.monotonic()
    with pytest.raises(TrackingServerUnreachable) as info:
        with job_run(EXP, tmp_path, "job", tags={}, params={}):
            pass
    assert time.monotonic() - start < 30
    assert isinstance(info.value, ValueError)  # ikrl's main() turns it into exit code 2
    assert_one_line_naming(str(info.value), uri)
    assert "connection refused" in str(info.value)

    # What the workflow's onstart calls fails the same way (a shorter budget: the bound is shown above).
    monkeypatch.setattr(store, "_PROBE_BUDGET", 1.0)
    for call in (lambda: init_tracking(EXP, tmp_path), lambda: start_parent_run(EXP, tmp_path, "workflow")):
        with pytest.raises(TrackingServerUnreachable, match=uri):
            call()
    assert list(tmp_path.iterdir()) == []  # nothing written into the project


def test_server_that_accepts_but_never_answers_fails_too(tmp_path: Path, monkeypatch):
    monkeypatch.setattr(store, "_PROBE_BUDGET", 2.0)
    monkeypatch.setattr(store, "_PROBE_TIMEOUT", 1.0)
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as hung:  # the kernel accepts, nobody reads
        hung.bind(("127.0.0.1", 0))
        hung.listen(8)
        uri = f"http://127.0.0.1:{hung.getsockname()[1]}"
        monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
        with pytest.raises(TrackingServerUnreachable) as info:
            init_tracking(EXP, tmp_path)
    assert_one_line_naming(str(info.value), uri)
    assert "no answer within" in str(info.value)


def test_ikrl_job_exits_2_in_one_line_when_server_does_not_answer(tmp_path: Path):
    uri = closed_port_uri()
    job = {"experiment": EXP, "config_name": "unit", "rule": "solve_grid", "wildcards": {"solver": "ccd"}}
    start = time.monotonic()
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "ikrl",
            "solve-grid",
            "--solver",
            "ccd",
            "--n-joints",
            "2",
            "--out",
            str(tmp_path / "grid.csv"),
            "--job",
            json.dumps(job),
        ],
        cwd=tmp_path,
        env={**child_env(uri), tracking.PROBE_SECONDS_ENV: "3"},
        capture_output=True,
        text=True,
        timeout=60,
    )  # fmt: skip  (the default 12 s bound is the in-process test's)
    assert time.monotonic() - start < 30, proc.stderr
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if uri in line]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("ikrl solve-grid: error: ")
    assert_one_line_naming(lines[0], uri)
    assert not (tmp_path / "grid.csv").exists()


# A SIGTERM handler that only takes note, like Snakemake's while onstart runs: the probe must still end.
SIGTERM_DURING_PROBE = textwrap.dedent("""
    import signal, sys
    from ikrl import process, tracking
    signal.signal(signal.SIGTERM, lambda signum, frame: None)
    print("PROBING", flush=True)
    tracking.init_tracking("unit-config", sys.argv[1])
""")


def test_sigterm_ends_the_probe(tmp_path: Path):
    proc = subprocess.Popen([sys.executable, "-c", SIGTERM_DURING_PROBE, str(tmp_path)],
                            env=child_env(closed_port_uri()), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert proc.stdout.readline() == "PROBING\n", proc.stderr.read()
        time.sleep(1.0)  # well inside the probe's retries
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)  # what it records, not how fast: a loaded host is slow to write
    finally:
        proc.kill()
    # 143, not the probe's own failure (exit 1 with a traceback) after its budget
    assert proc.returncode == 128 + signal.SIGTERM, err


@pytest.mark.slow
def test_workflow_onstart_fails_in_one_line_when_server_does_not_answer(tmp_path: Path):
    uri = closed_port_uri()
    project = copy_project(tmp_path / "project")
    start = time.monotonic()
    result = snakemake(project, "--cores", "1", TABLE, "--configfile", SMOKE, tracking_uri=uri, timeout=120,
                       env={**os.environ, tracking.PROBE_SECONDS_ENV: "3"})  # fmt: skip
    assert result.returncode != 0
    assert time.monotonic() - start < 90  # Snakemake builds the DAG first; the probe itself takes < 30 s
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if uri in line]
    assert len(lines) == 1 and lines[0].startswith("onstart: "), result.stderr[-3000:]
    assert_one_line_naming(lines[0], uri)
    assert {path.name for path in project.iterdir()} <= {*WORKFLOW_FILES, ".snakemake"}  # no job ran
