"""MLflow tracking for the benchmark: the one module of ikrl that imports mlflow.

What you find where in MLflow (``mlflow ui --backend-store-uri sqlite:///mlflow.db``
in the project root, or the server named by ``MLFLOW_TRACKING_URI``):

* **Experiment** -- one per benchmark configuration (the workflow passes the
  config name). Created once by :func:`init_tracking` before jobs fan out.
* **Parent run** -- one per workflow invocation (:func:`start_parent_run` /
  :func:`end_parent_run`); it holds the invocation's tags (config, git commit).
* **Child runs** -- one per workflow job (:func:`job_run`), nested under the
  parent through the ``mlflow.parentRunId`` tag. A child run carries

  - *tags*: whatever the workflow passes (Snakemake rule, each wildcard, config
    name, git commit); ``error`` when the job failed or was killed;
  - *params*: the job's resolved settings, nested keys flattened with dots
    (``agent.lr``), values as strings truncated to MLflow's length limit;
  - *metrics*: scalars and per-step series (``log_metric_series``);
  - *artifacts*: files the job logs, stored under the experiment's artifact
    location (``<project_root>/mlartifacts/<experiment>/<run_id>/artifacts``
    for the default SQLite store; proxied by the server otherwise);
  - *status*: FINISHED, FAILED (exception in the job) or KILLED (SIGTERM or
    Ctrl-C, e.g. Snakemake or SLURM cancelling the job).

Storage: by default ``sqlite:///<project_root>/mlflow.db``; ``MLFLOW_TRACKING_URI``
overrides it (e.g. ``http://127.0.0.1:5000`` of an ``mlflow server``). A server
that does not answer fails fast (:class:`TrackingServerUnreachable`, within
about 12 s) instead of MLflow's minutes of silent retries.

Concurrency: Snakemake runs several jobs at once, all writing to one SQLite
file. Only :func:`init_tracking` creates the schema and the experiment; jobs
only look them up. Every write goes through :func:`_retry`, which backs off and
retries when SQLite reports the database as locked (MLflow already sets a 20 s
``busy_timeout``; the retry covers the cases where SQLite refuses at once to
avoid a deadlock). Writes are batched (``log_batch``) and no transaction stays
open while the job computes.
"""

from __future__ import annotations

import contextlib
import getpass
import http.client
import json
import logging
import os
import random
import re
import signal
import socket
import ssl
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any, TypeVar

try:
    import fcntl
except ImportError:  # Windows
    fcntl = None

from mlflow import MlflowClient
from mlflow.entities import Metric, Param, RunStatus
from mlflow.exceptions import MlflowException

from ikrl import kernels
from ikrl.process import GONE, HOST_TAG, PID_TAG, hostname, process_state, process_tags

__all__ = [
    "JobKilled",
    "JobRun",
    "PARENT_RUN_ENV",
    "TrackingNotInitialized",
    "TrackingServerUnreachable",
    "end_parent_run",
    "flatten_params",
    "git_commit",
    "init_tracking",
    "job_run",
    "resolve_tracking_uri",
    "start_parent_run",
]

_log = logging.getLogger(__name__)
_command_log = logging.getLogger("ikrl")

PathLike = str | os.PathLike[str]
T = TypeVar("T")

DB_FILENAME = "mlflow.db"
ARTIFACTS_DIRNAME = "mlartifacts"
PARENT_RUN_ID_TAG = "mlflow.parentRunId"  # the tag the MLflow UI nests runs by
KERNELS_TAG = "ikrl.kernel_dispatch"  # "default" or the dispatch variables set, e.g. "MKL_CBWR=COMPATIBLE"
# The workflow opens the parent run in onstart and hands its id to the jobs through this variable.
PARENT_RUN_ENV = "IKRL_MLFLOW_PARENT_RUN_ID"

# MLflow's limits (mlflow.utils.validation): values past them are rejected.
_MAX_PARAM_VALUE = 6000
_MAX_TAG_VALUE = 5000  # below MLflow's 8000 so an error message never trips it
_MAX_PARAMS_PER_BATCH = 100
_MAX_METRICS_PER_BATCH = 1000

# Retry budget for "database is locked": each attempt already waits up to
# SQLite's busy_timeout, so a handful of attempts rides out any real contention.
_RETRY_ATTEMPTS = 10
_RETRY_BASE_DELAY = 0.05
_RETRY_MAX_DELAY = 3.0
_LOCK_MARKERS = ("database is locked", "database table is locked", "database is busy")

# Reachability probe of an http(s) tracking server (:func:`_check_server`): short
# attempts, retried for a few seconds (a server still starting up), then give up.
_PROBE_BUDGET = 12.0  # seconds in all; IKRL_TRACKING_PROBE_SECONDS overrides it (a server slow to start)
PROBE_SECONDS_ENV = "IKRL_TRACKING_PROBE_SECONDS"
_PROBE_TIMEOUT = 3.0  # per attempt
_PROBE_INTERVAL = 1.0  # between attempts
# Answers of a proxy in front of a server that is down; MLflow retries them for minutes too.
_PROBE_DOWN_STATUSES = (502, 503, 504)


class TrackingNotInitialized(RuntimeError):
    """The tracking database or the experiment does not exist yet."""


class TrackingServerUnreachable(ValueError):
    """The http(s) tracking server of ``MLFLOW_TRACKING_URI`` does not answer.

    A ``ValueError`` so that ``ikrl`` reports it as one line with exit code 2;
    the message names the URI and what to check.
    """


class JobKilled(SystemExit):
    """Raised inside :func:`job_run` when the process receives SIGTERM.

    A ``SystemExit`` so that ``except Exception`` in job code does not swallow
    it, and so that, left unhandled, the process exits with the conventional
    code 128 + signal number.
    """

    def __init__(self, signum: int = signal.SIGTERM) -> None:
        super().__init__(128 + signum)
        self.signum = signum

    def __str__(self) -> str:
        return f"received {signal.Signals(self.signum).name}"


# --------------------------------------------------------------------------- URIs


def resolve_tracking_uri(project_root: PathLike) -> str:
    """``MLFLOW_TRACKING_URI`` if set, else ``sqlite:///<abs project_root>/mlflow.db``."""
    env_uri = os.environ.get("MLFLOW_TRACKING_URI", "").strip()
    if env_uri:
        return env_uri
    return "sqlite:///" + str(Path(project_root).resolve() / DB_FILENAME)


def _sqlite_path(uri: str) -> Path | None:
    """The database file of a ``sqlite:///`` URI, None for other backends."""
    if not uri.startswith("sqlite:///"):
        return None
    return Path(uri[len("sqlite:///") :].split("?", 1)[0])


def _writes_store_directly(uri: str) -> bool:
    # A tracking server chooses (and proxies) artifact locations itself; only a
    # database or directory we write directly needs one pointed into the project.
    return not uri.startswith(("http://", "https://", "databricks"))


def _artifact_location(project_root: PathLike, experiment_name: str) -> str:
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", experiment_name).strip("._") or "experiment"
    return (Path(project_root).resolve() / ARTIFACTS_DIRNAME / safe).as_uri()


# ------------------------------------------------------------------------- probe


def _check_server(uri: str) -> None:
    """Raise :class:`TrackingServerUnreachable` unless the http(s) server at ``uri`` answers.

    Why: MLflow's HTTP client retries a refused or hung connection with backoff
    for minutes, silently (``MLFLOW_HTTP_REQUEST_MAX_RETRIES``, 7 by default with
    ``MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR`` 2: about 4 min), so a job or the
    workflow's ``onstart`` would hang instead of failing.
    One GET of the server's ``/health`` with a short timeout, retried for at most
    ``_PROBE_BUDGET`` seconds (or ``$IKRL_TRACKING_PROBE_SECONDS``), settles it cheaply. Any HTTP answer but a proxy's
    502/503/504 counts as answering: errors past that are MLflow's to report.
    Other URIs (SQLite, file stores, databricks) are not probed.
    """
    parts = urllib.parse.urlsplit(uri)
    if parts.scheme not in ("http", "https"):
        return
    host = parts.hostname or ""
    port = parts.port or (443 if parts.scheme == "https" else 80)
    netloc = f"[{host}]" if ":" in host else host
    if parts.port:
        netloc += f":{parts.port}"
    # Credentials in the URI stay out of the probe's URL and out of the message.
    shown = urllib.parse.urlunsplit((parts.scheme, netloc, parts.path, "", "")) if "@" in parts.netloc else uri
    url = urllib.parse.urlunsplit((parts.scheme, netloc, parts.path.rstrip("/") + "/health", "", ""))

    # SIGTERM must end the wait at once, also where the current handler only takes
    # note of it (Snakemake's, during onstart): it raises JobKilled meanwhile.
    guard = _SigtermGuard()
    guard.install()
    try:
        start = time.monotonic()
        deadline = start + float(os.environ.get(PROBE_SECONDS_ENV, _PROBE_BUDGET))
        attempts = 0
        while True:
            attempts += 1
            timeout = max(0.1, min(_PROBE_TIMEOUT, deadline - time.monotonic()))
            reason = _probe_once(url, timeout)
            if reason is None:
                return
            if time.monotonic() + _PROBE_INTERVAL >= deadline:
                break
            time.sleep(_PROBE_INTERVAL)
    finally:
        guard.restore()
    tries = f"{attempts} {'try' if attempts == 1 else 'tries'} in {time.monotonic() - start:.0f} s"
    raise TrackingServerUnreachable(
        f"MLflow tracking server {shown} does not answer ({reason}; {tries}): "
        "check that it runs there and that this machine can reach it "
        f"(e.g. start it with `mlflow server --host {host} --port {port} ...`, see the README's MLflow section), "
        "or unset MLFLOW_TRACKING_URI to use the project's SQLite store"
    )


def _probe_once(url: str, timeout: float) -> str | None:
    """None when ``url`` gives an HTTP answer, else why not (a few words)."""
    context = None
    if url.startswith("https:"):
        # Only liveness is probed here; MLflow's own client verifies the certificate
        # (MLFLOW_TRACKING_INSECURE_TLS / MLFLOW_TRACKING_SERVER_CERT_PATH).
        context = ssl.create_default_context()
        context.check_hostname = False
        context.verify_mode = ssl.CERT_NONE
    try:
        with urllib.request.urlopen(url, timeout=timeout, context=context) as response:
            status = response.status
    except urllib.error.HTTPError as error:
        status = error.code
    except urllib.error.URLError as error:
        return _describe(error.reason, timeout)
    except (OSError, ValueError, http.client.HTTPException) as error:  # read timeout, reset, garbage
        return _describe(error, timeout)
    return f"HTTP {status}" if status in _PROBE_DOWN_STATUSES else None


def _describe(error: object, timeout: float) -> str:
    if isinstance(error, ConnectionRefusedError):
        return "connection refused"
    if isinstance(error, (TimeoutError, socket.timeout)):
        return f"no answer within {timeout:g} s"
    if isinstance(error, socket.gaierror):
        return f"host name not resolved: {error.strerror or error}"
    return " ".join(str(error).split()) or type(error).__name__


# -------------------------------------------------------------------------- retry


def _is_locked_error(exc: BaseException) -> bool:
    return any(marker in str(exc).lower() for marker in _LOCK_MARKERS)


def _retry(fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """Call ``fn``, retrying with jittered exponential backoff while SQLite is locked.

    Safe for writes: a locked SQLite transaction is rolled back, so nothing was
    written by the failed attempt.
    """
    for attempt in range(1, _RETRY_ATTEMPTS + 1):
        try:
            return fn(*args, **kwargs)
        except MlflowException as exc:
            if attempt == _RETRY_ATTEMPTS or not _is_locked_error(exc):
                raise
            delay = min(_RETRY_MAX_DELAY, _RETRY_BASE_DELAY * 2**attempt)
            delay *= random.uniform(0.5, 1.5)  # de-synchronise the competing jobs
            _log.warning(
                "MLflow store is locked (%s, attempt %d/%d); retrying in %.2f s",
                getattr(fn, "__name__", "call"),
                attempt,
                _RETRY_ATTEMPTS,
                delay,
            )
            time.sleep(delay)
    raise AssertionError("unreachable")


class _DropLockedTracebacks(logging.Filter):
    """MLflow logs a full traceback for every locked-database error; we retry
    those and log one line instead, so the job logs stay readable."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not _is_locked_error(record.getMessage())


logging.getLogger("mlflow.store.db.utils").addFilter(_DropLockedTracebacks())


# ------------------------------------------------------------------------ clients


def _client(project_root: PathLike, *, create: bool = False) -> MlflowClient:
    """A client for the project's store. Only ``create=True`` (init) may create
    the SQLite file: opening an empty file runs MLflow's schema migration, which
    must never happen in parallel jobs."""
    uri = resolve_tracking_uri(project_root)
    db = _sqlite_path(uri)
    if db is not None and not create and not db.is_file():
        raise TrackingNotInitialized(
            f"No MLflow database at {db}. Run ikrl.tracking.init_tracking(...) once "
            "before the jobs (the workflow does so on start)."
        )
    if db is not None:
        db.parent.mkdir(parents=True, exist_ok=True)
    _check_server(uri)
    return _retry(MlflowClient, tracking_uri=uri)


def _lookup_experiment(client: MlflowClient, experiment_name: str) -> str:
    exp = _retry(client.get_experiment_by_name, experiment_name)
    if exp is None or exp.lifecycle_stage != "active":
        raise TrackingNotInitialized(
            f"MLflow experiment {experiment_name!r} does not exist (or is deleted) at "
            f"{client.tracking_uri}. Run ikrl.tracking.init_tracking({experiment_name!r}, "
            "project_root) once before starting jobs."
        )
    return exp.experiment_id


def init_tracking(
    experiment_name: str,
    project_root: PathLike,
    tags: Mapping[str, Any] | None = None,
) -> str:
    """Create the database schema and the experiment if needed; return its id.

    Idempotent. Call it once before jobs fan out (Snakefile ``onstart`` or a
    first rule); jobs only look the experiment up. Two workflows started at once on a
    fresh project both call it: the first creates the SQLite schema, the other waits.
    """
    with _init_lock(_sqlite_path(resolve_tracking_uri(project_root))):
        return _init_tracking(experiment_name, project_root, tags)


@contextlib.contextmanager
def _init_lock(db: Path | None) -> Iterator[None]:
    """An exclusive lock beside a SQLite store (``mlflow.db-init.lock``): MLflow's schema
    migration of a new file fails in the second of two processes that run it at once."""
    if db is None or fcntl is None:  # a server's store migrates itself; no flock on Windows
        yield
        return
    db.parent.mkdir(parents=True, exist_ok=True)
    with open(db.with_name(db.name + "-init.lock"), "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _init_tracking(experiment_name: str, project_root: PathLike, tags: Mapping[str, Any] | None) -> str:
    client = _client(project_root, create=True)
    exp = _retry(client.get_experiment_by_name, experiment_name)
    if exp is None:
        location = (
            _artifact_location(project_root, experiment_name) if _writes_store_directly(client.tracking_uri) else None
        )
        try:
            exp_id = _retry(client.create_experiment, experiment_name, artifact_location=location)
        except MlflowException as exc:
            # Another init won the race: fine, use its experiment.
            if exc.error_code != "RESOURCE_ALREADY_EXISTS":
                raise
            exp_id = _lookup_experiment(client, experiment_name)
    else:
        exp_id = exp.experiment_id
        if exp.lifecycle_stage != "active":
            # A deleted experiment still owns its name; bring it back rather than
            # fail every future workflow run with "already exists".
            _retry(client.restore_experiment, exp_id)
    for key, value in (tags or {}).items():
        _retry(client.set_experiment_tag, exp_id, key, _truncate(str(value), _MAX_TAG_VALUE))
    return exp_id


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
    client = _client(project_root)
    exp_id = _lookup_experiment(client, experiment_name)
    run = _retry(client.create_run, exp_id, run_name=run_name, tags=_tags(tags))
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
    status = status.upper()
    RunStatus.from_string(status)  # fail on a typo before touching the store
    _retry(_client(project_root).set_terminated, run_id, status=status)


# ------------------------------------------------------------------------ job run


def flatten_params(params: Mapping[str, Any], prefix: str = "") -> dict[str, str]:
    """Flatten nested mappings to dotted keys with string values fit for MLflow."""
    flat: dict[str, str] = {}
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            flat.update(flatten_params(value, prefix=f"{name}."))
        else:
            flat[name] = _truncate(str(value), _MAX_PARAM_VALUE)
    return flat


def _truncate(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _tags(tags: Mapping[str, Any] | None) -> dict[str, str]:
    out = {k: _truncate(str(v), _MAX_TAG_VALUE) for k, v in (tags or {}).items()}
    with contextlib.suppress(Exception):  # no user name in some containers
        out.setdefault("mlflow.user", getpass.getuser())
    for key, value in process_tags().items():  # lets mlflow-cleanup tell a SIGKILLed run from a live one
        out.setdefault(key, value)
    out.setdefault(KERNELS_TAG, kernels.describe())  # which CPU kernels made its numbers (docs/reproducibility.md)
    return out


def _now_ms() -> int:
    return int(time.time() * 1000)


def _chunks(items: list[T], size: int) -> Iterator[list[T]]:
    for start in range(0, len(items), size):
        yield items[start : start + size]


class JobRun:
    """Handle on the MLflow run of one job; every write is retried and batched."""

    def __init__(
        self,
        client: MlflowClient,
        run_id: str,
        experiment_id: str,
        artifact_uri: str,
        tags: Mapping[str, str] | None = None,
    ):
        self._client = client
        self.run_id = run_id
        self.experiment_id = experiment_id
        self.artifact_uri = artifact_uri
        self.tags = dict(tags or {})
        self.name = self.tags.get("mlflow.runName", "")

    @contextlib.contextmanager
    def child(self, run_name: str, *, tags: Mapping[str, Any] | None = None) -> Iterator[JobRun]:
        """A run nested under this one (one seed of a population job): this run's tags plus ``tags``.

        It ends FINISHED when the block exits normally, KILLED on SIGTERM / KeyboardInterrupt and
        FAILED on any other exception (the ``error`` tag says why; the exception propagates)."""
        inherited = {k: v for k, v in self.tags.items() if k not in (PARENT_RUN_ID_TAG, "mlflow.runName")}
        run_tags = {**inherited, **_tags(tags)}
        run_tags[PARENT_RUN_ID_TAG] = self.run_id
        run = _retry(self._client.create_run, self.experiment_id, run_name=run_name, tags=run_tags)
        child = JobRun(
            self._client,
            run.info.run_id,
            self.experiment_id,
            run.info.artifact_uri,
            {**run_tags, "mlflow.runName": run_name},
        )
        try:
            yield child
        except (JobKilled, KeyboardInterrupt) as exc:
            _close_run(child, "KILLED", exc)
            raise
        except BaseException as exc:
            _close_run(child, "FAILED", exc)
            raise
        else:
            _retry(self._client.set_terminated, child.run_id, status="FINISHED")

    def log_metrics(self, metrics: Mapping[str, float], step: int | None = None) -> None:
        """Log several scalar metrics at one step in a single write."""
        ts = _now_ms()
        batch = [Metric(k, float(v), ts, step or 0) for k, v in metrics.items()]
        for chunk in _chunks(batch, _MAX_METRICS_PER_BATCH):
            _retry(self._client.log_batch, self.run_id, metrics=chunk)

    def log_metric_rows(self, rows: Iterable[tuple[int, Mapping[str, float]]]) -> None:
        """Log many steps' metrics at once: ``(step, {name: value})`` pairs, in batched writes."""
        ts = _now_ms()
        batch = [Metric(k, float(v), ts, step) for step, metrics in rows for k, v in metrics.items()]
        for chunk in _chunks(batch, _MAX_METRICS_PER_BATCH):
            _retry(self._client.log_batch, self.run_id, metrics=chunk)

    def log_metric_series(self, name: str, values: Iterable[float], start_step: int = 0) -> None:
        """Log ``values`` as steps ``start_step, start_step + 1, ...`` of one metric."""
        ts = _now_ms()
        batch = [Metric(name, float(v), ts, start_step + i) for i, v in enumerate(values)]
        for chunk in _chunks(batch, _MAX_METRICS_PER_BATCH):
            _retry(self._client.log_batch, self.run_id, metrics=chunk)

    def log_params(self, params: Mapping[str, Any]) -> None:
        """Log more params (nested keys flattened); MLflow params cannot change later."""
        batch = [Param(k, v) for k, v in flatten_params(params).items()]
        for chunk in _chunks(batch, _MAX_PARAMS_PER_BATCH):
            _retry(self._client.log_batch, self.run_id, params=chunk)

    def set_tag(self, key: str, value: Any) -> None:
        _retry(self._client.set_tag, self.run_id, key, _truncate(str(value), _MAX_TAG_VALUE))

    def log_artifact(self, path: PathLike, artifact_path: str | None = None) -> None:
        """Copy a file (or a directory's contents) into the run's artifacts."""
        path = os.fspath(path)
        if os.path.isdir(path):
            self._client.log_artifacts(self.run_id, path, artifact_path)
        else:
            self._client.log_artifact(self.run_id, path, artifact_path)


class _SigtermGuard:
    """Turns SIGTERM into :class:`JobKilled` while a job runs.

    Once the job is finishing (the run is being closed), a SIGTERM is only
    remembered, so the status write is not cut off half-way; it is re-delivered
    to the previous handler after that handler is back in place.
    """

    def __init__(self) -> None:
        self.installed = False
        self.finishing = False
        self.pending: int | None = None
        self._previous: Any = None

    def _handle(self, signum: int, frame: Any) -> None:
        if self.finishing:
            self.pending = signum
            return
        self.finishing = True  # a second SIGTERM must not interrupt the cleanup
        raise JobKilled(signum)

    def install(self) -> None:
        # Python only lets the main thread set signal handlers; elsewhere the
        # job simply keeps the default behaviour.
        if threading.current_thread() is not threading.main_thread():
            return
        self._previous = signal.signal(signal.SIGTERM, self._handle)
        self.installed = True

    def restore(self) -> None:
        if not self.installed:
            return
        previous = signal.SIG_DFL if self._previous is None else self._previous
        signal.signal(signal.SIGTERM, previous)
        self.installed = False
        if self.pending is not None:
            os.kill(os.getpid(), self.pending)


@contextlib.contextmanager
def job_run(
    experiment_name: str,
    project_root: PathLike,
    run_name: str,
    *,
    tags: Mapping[str, Any] | None = None,
    params: Mapping[str, Any] | None = None,
    parent_run_id: str | None = None,
) -> Iterator[JobRun]:
    """One MLflow run for one workflow job.

    The run ends FINISHED on normal exit, FAILED on an exception and KILLED on
    SIGTERM or KeyboardInterrupt; for the latter two the ``error`` tag says why
    and the exception propagates. The experiment must exist
    (:func:`init_tracking`); otherwise :class:`TrackingNotInitialized` is raised.
    """
    client = _client(project_root)
    exp_id = _lookup_experiment(client, experiment_name)
    with _open_job_run(client, exp_id, run_name, tags, params, parent_run_id) as job:
        yield job


@contextlib.contextmanager
def _open_job_run(
    client: MlflowClient,
    exp_id: str,
    run_name: str,
    tags: Mapping[str, Any] | None,
    params: Mapping[str, Any] | None,
    parent_run_id: str | None,
) -> Iterator[JobRun]:
    """:func:`job_run` once the experiment is looked up."""
    run_tags = _tags(tags)
    if parent_run_id:
        run_tags[PARENT_RUN_ID_TAG] = parent_run_id
    run = _retry(client.create_run, exp_id, run_name=run_name, tags=run_tags)
    job = JobRun(client, run.info.run_id, exp_id, run.info.artifact_uri, {**run_tags, "mlflow.runName": run_name})

    guard = _SigtermGuard()
    guard.install()
    try:
        if params:
            job.log_params(params)
        yield job
    except (JobKilled, KeyboardInterrupt) as exc:
        guard.finishing = True
        _close_run(job, "KILLED", exc)
        raise
    except SystemExit as exc:
        guard.finishing = True
        # sys.exit(0) inside a job is a normal end, not a failure.
        if exc.code in (0, None):
            _retry(client.set_terminated, job.run_id, status="FINISHED")
        else:
            _close_run(job, "FAILED", exc)
        raise
    except BaseException as exc:
        guard.finishing = True
        _close_run(job, "FAILED", exc)
        raise
    else:
        guard.finishing = True
        _retry(client.set_terminated, job.run_id, status="FINISHED")
    finally:
        guard.restore()


def _close_run(job: JobRun, status: str, exc: BaseException) -> None:
    """Record why the job ended; never mask the job's own exception."""
    try:
        job.set_tag("error", f"{type(exc).__name__}: {exc}")
        _retry(job._client.set_terminated, job.run_id, status=status)
    except Exception:
        _log.exception("could not mark MLflow run %s as %s", job.run_id, status)


# --------------------------------------------------------------------------- git


def git_commit(project_root: PathLike) -> str:
    """HEAD's commit hash, with ``-dirty`` if tracked files changed; else ``unknown``."""

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", os.fspath(project_root), *args],
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        # Untracked files (outputs, mlflow.db) do not make the code dirty.
        dirty = git("status", "--porcelain", "--untracked-files=no")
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
    client = _client(project_root)
    if experiment_names is None:
        ids = [exp.experiment_id for exp in _retry(client.search_experiments)]
    else:
        ids = [_lookup_experiment(client, name) for name in experiment_names]
    if not ids:
        return []
    runs = _retry(client.search_runs, ids, filter_string=_RUNNING, max_results=_MAX_SEARCH_RESULTS)
    return _gone(runs)


def mark_orphaned(run: Any, project_root: PathLike, status: str = "FAILED") -> None:
    """End an orphaned run with ``status``, saying why in its ``error`` tag."""
    _mark_gone(_client(project_root), run, status, "marked by ikrl mlflow-cleanup")


_RUNNING = "attributes.status = 'RUNNING'"
_MAX_SEARCH_RESULTS = 50_000  # the most one search of MLflow's stores returns


def _gone(runs: Iterable[Any]) -> list[Any]:
    """The runs whose recorded process is gone (on this host): the one test of it, :func:`process_state`."""
    return [run for run in runs if process_state(run.data.tags) == GONE]


def _mark_gone(client: MlflowClient, run: Any, status: str, marked_by: str) -> None:
    tags = run.data.tags
    reason = f"process {tags.get(PID_TAG)} on {tags.get(HOST_TAG)} is gone (killed with SIGKILL?); {marked_by}"
    _retry(client.set_tag, run.info.run_id, "error", reason)
    _retry(client.set_terminated, run.info.run_id, status=status)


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
    runs = _retry(client.search_runs, [exp_id], filter_string=" AND ".join(terms), max_results=_MAX_SEARCH_RESULTS)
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


# ------------------------------------------------------------------ what a command logs to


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
    client = _client(project_root)
    exp_id = _lookup_experiment(client, experiment)
    job_tags = {
        key: value for key, value in _tags(tags).items() if key == "snakemake.rule" or key.startswith("wildcard.")
    }
    label = " ".join([rule, *(f"{key}={value}" for key, value in wildcards.items())])
    try:
        _close_gone_runs_of(client, exp_id, job_tags, label)
    except MlflowException as error:  # the job runs all the same; mlflow-cleanup can close them later
        _log.warning("could not close the runs left RUNNING by earlier attempts of %s: %s", label, error)
    with _open_job_run(client, exp_id, run_name, tags, params, os.environ.get(PARENT_RUN_ENV)) as run:
        yield run


class NoTracking:
    """Stands in for an MLflow run when a command runs outside the workflow: params and metrics go to the
    command's log (logger ``ikrl``)."""

    def log_metrics(self, metrics: Mapping[str, float], step: int | None = None) -> None:
        _command_log.info("metrics%s: %s", "" if step is None else f" @ {step}", dict(metrics))

    def log_metric_series(self, name: str, values, start_step: int = 0) -> None:
        pass

    def log_metric_rows(self, rows) -> None:
        pass

    def log_artifact(self, path, artifact_path: str | None = None) -> None:
        pass

    def log_params(self, params: Mapping[str, Any]) -> None:
        _command_log.info("params: %s", dict(params))

    def set_tag(self, key: str, value: Any) -> None:
        pass

    @contextlib.contextmanager
    def child(self, run_name: str, *, tags: Mapping[str, Any] | None = None):
        yield self


class BufferedMetrics:
    """Collects per-episode metrics and writes them in batches (one store write per ``every`` rows)."""

    def __init__(self, run, every: int = 50) -> None:
        self.run, self.every, self.rows = run, every, []

    def log_metrics(self, metrics: Mapping[str, float], step: int | None = None) -> None:
        self.rows.append((step or 0, dict(metrics)))
        if len(self.rows) >= self.every:
            self.flush()

    def flush(self) -> None:
        if self.rows:
            self.run.log_metric_rows(self.rows)
            self.rows = []


@contextlib.contextmanager
def seed_runs(run, seeds: list[int]):
    """One run per seed of a population job, nested under the job's run, and a buffered metrics logger for
    each; they end with the block (FAILED or KILLED with the job if it fails), their buffers flushed."""
    name = getattr(run, "name", "") or "job"
    with contextlib.ExitStack() as stack:
        children = [
            stack.enter_context(run.child(f"{name}-seed={seed}", tags={"wildcard.seed": seed, "population.seed": seed}))
            for seed in seeds
        ]
        for seed, child in zip(seeds, children):
            child.log_params({"seed": seed, "population_seeds": " ".join(map(str, seeds))})
        loggers = [BufferedMetrics(child) for child in children]
        try:
            yield children, loggers
        finally:
            for logger in loggers:  # what was learnt before a failure stays visible in MLflow
                logger.flush()
