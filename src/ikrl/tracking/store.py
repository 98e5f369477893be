"""The MLflow store: where it is (the tracking URI), reaching it (the server probe, retries while SQLite is
locked), and creating its schema and experiment once (:func:`init_tracking`).

Storage: by default ``sqlite:///<project_root>/mlflow.db``; ``MLFLOW_TRACKING_URI``
overrides it (e.g. ``http://127.0.0.1:5000`` of an ``mlflow server``). A server
that does not answer fails fast (:class:`TrackingServerUnreachable`, within
about 12 s) instead of MLflow's minutes of silent retries.

Concurrency: Snakemake runs several jobs at once, all writing to one SQLite
file. Only :func:`init_tracking` creates the schema and the experiment; jobs
only look them up. Opening the store and every write go through :func:`retry`,
which backs off and retries when SQLite reports the database as locked (MLflow
sets a 20 s ``busy_timeout`` in its sessions; the retry covers the cases where
SQLite refuses at once to avoid a deadlock, and the store's constructor, which
reads the schema outside those sessions, with SQLite's default 5 s). Writes are
batched (``log_batch``) and no transaction stays open while the job computes.

SIGTERM: waiting on the store (the probe) and running a job both end at once on it, as :class:`JobKilled`
(:class:`SigtermGuard`).

mlflow itself is imported where the store is first used, not with this package: the training loops import
the package's run protocol (``ikrl.tracking.runs``), and a command run by hand (no ``--job``) never needs it.
"""

from __future__ import annotations

import contextlib
import http.client
import logging
import os
import random
import re
import signal
import socket
import ssl
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

try:
    import fcntl
except ImportError:  # Windows
    fcntl = None  # type: ignore[assignment]  # the module or None: callers test for None

if TYPE_CHECKING:
    from mlflow import MlflowClient

_log = logging.getLogger(__name__)

PathLike = str | os.PathLike[str]
T = TypeVar("T")

DB_FILENAME = "mlflow.db"
ARTIFACTS_DIRNAME = "mlartifacts"

# MLflow's limits (mlflow.utils.validation): values past them are rejected.
MAX_PARAM_VALUE = 6000
MAX_TAG_VALUE = 5000  # below MLflow's 8000 so an error message never trips it


# Retry budget for "database is locked": each attempt already waits up to
# SQLite's busy_timeout, so a handful of attempts rides out any real contention.
_RETRY_ATTEMPTS = 10
_RETRY_BASE_DELAY = 0.05
_RETRY_MAX_DELAY = 3.0
_LOCK_MARKERS = ("database is locked", "database table is locked", "database is busy")

# Reachability probe of an http(s) tracking server (:func:`check_server`): short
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


def truncate(text: str, limit: int) -> str:
    """``text`` cut to ``limit`` characters (ending in "..."), MLflow's most for a param or tag value."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


# --------------------------------------------------------------------------- URIs


def resolve_tracking_uri(project_root: PathLike) -> str:
    """``MLFLOW_TRACKING_URI`` if set, else ``sqlite:///<abs project_root>/mlflow.db``."""
    env_uri = os.environ.get("MLFLOW_TRACKING_URI", "").strip()
    if env_uri:
        return env_uri
    return "sqlite:///" + str(Path(project_root).resolve() / DB_FILENAME)


def sqlite_path(uri: str) -> Path | None:
    """The database file of a ``sqlite:///`` URI, None for other backends."""
    if not uri.startswith("sqlite:///"):
        return None
    return Path(uri[len("sqlite:///") :].split("?", 1)[0])


def writes_store_directly(uri: str) -> bool:
    # A tracking server chooses (and proxies) artifact locations itself; only a
    # database or directory we write directly needs one pointed into the project.
    return not uri.startswith(("http://", "https://", "databricks"))


def artifact_location(project_root: PathLike, experiment_name: str) -> str:
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", experiment_name).strip("._") or "experiment"
    return (Path(project_root).resolve() / ARTIFACTS_DIRNAME / safe).as_uri()


# ------------------------------------------------------------------------- probe


def check_server(uri: str) -> None:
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
    guard = SigtermGuard()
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


def _is_locked_error(exc: BaseException | str) -> bool:
    return any(marker in str(exc).lower() for marker in _LOCK_MARKERS)


class TrackingServerLost(TrackingServerUnreachable):
    """The tracking server stopped answering mid-job, past MLflow's own HTTP retries
    (``MLFLOW_HTTP_REQUEST_MAX_RETRIES``): one line naming the server, not MLflow's traceback."""


# What MLflow's REST client says once its retries of a server that does not answer are spent.
_UNREACHABLE_MARKERS = ("max retries exceeded", "connection refused", "failed to establish a new connection")


def _unreachable(exc: BaseException) -> TrackingServerLost | None:
    text = str(exc)
    if not any(marker in text.lower() for marker in _UNREACHABLE_MARKERS):
        return None
    uri = os.environ.get("MLFLOW_TRACKING_URI", "the tracking server")
    cause = "connection refused" if "refused" in text.lower() else "no answer"
    return TrackingServerLost(f"tracking server {uri} stopped answering ({cause}, after MLflow's retries)")


def retry(fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """Call ``fn``, retrying with jittered exponential backoff while SQLite is locked.

    Safe for writes: a locked SQLite transaction is rolled back, so nothing was
    written by the failed attempt. A server that no longer answers, once MLflow's
    own HTTP retries are spent, raises :class:`TrackingServerLost`.
    """
    from mlflow.exceptions import MlflowException
    from sqlalchemy.exc import OperationalError

    for attempt in range(1, _RETRY_ATTEMPTS + 1):
        try:
            return fn(*args, **kwargs)
        # OperationalError: what the store's constructor raises unwrapped (it reads the schema outside
        # MLflow's sessions, so without their busy_timeout: SQLite's 5 s, then "database is locked").
        except (MlflowException, OperationalError) as exc:
            if isinstance(exc, MlflowException) and (gone := _unreachable(exc)) is not None:
                raise gone from None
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


def open_client(project_root: PathLike, *, create: bool = False) -> MlflowClient:
    """A client for the project's store. Only ``create=True`` (init) may create
    the SQLite file: opening an empty file runs MLflow's schema migration, which
    must never happen in parallel jobs."""
    uri = resolve_tracking_uri(project_root)
    db = sqlite_path(uri)
    if db is not None and not create and not db.is_file():
        raise TrackingNotInitialized(
            f"No MLflow database at {db}. Run ikrl.tracking.init_tracking(...) once "
            "before the jobs (the workflow does so on start)."
        )
    if db is not None:
        db.parent.mkdir(parents=True, exist_ok=True)
    check_server(uri)
    from mlflow import MlflowClient  # seconds to import: after the probe, whose wait a SIGTERM ends

    return retry(MlflowClient, tracking_uri=uri)


def lookup_experiment(client: MlflowClient, experiment_name: str) -> str:
    exp = retry(client.get_experiment_by_name, experiment_name)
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
    with _init_lock(sqlite_path(resolve_tracking_uri(project_root))):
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
    client = open_client(project_root, create=True)
    from mlflow.exceptions import MlflowException  # imported with the client, after the probe

    exp = retry(client.get_experiment_by_name, experiment_name)
    if exp is None:
        location = (
            artifact_location(project_root, experiment_name) if writes_store_directly(client.tracking_uri) else None
        )
        try:
            exp_id = retry(client.create_experiment, experiment_name, artifact_location=location)
        except MlflowException as exc:
            # Another init won the race: fine, use its experiment.
            if exc.error_code != "RESOURCE_ALREADY_EXISTS":
                raise
            exp_id = lookup_experiment(client, experiment_name)
    else:
        exp_id = exp.experiment_id
        if exp.lifecycle_stage != "active":
            # A deleted experiment still owns its name; bring it back rather than
            # fail every future workflow run with "already exists".
            retry(client.restore_experiment, exp_id)
    for key, value in (tags or {}).items():
        retry(client.set_experiment_tag, exp_id, key, truncate(str(value), MAX_TAG_VALUE))
    return exp_id


# ------------------------------------------------------------------------ SIGTERM


class JobKilled(SystemExit):
    """Raised inside a job's run (``ikrl.tracking.runs``) or the probe's wait when the process receives SIGTERM.

    A ``SystemExit`` so that ``except Exception`` in job code does not swallow
    it, and so that, left unhandled, the process exits with the conventional
    code 128 + signal number.
    """

    def __init__(self, signum: int = signal.SIGTERM) -> None:
        super().__init__(128 + signum)
        self.signum = signum

    def __str__(self) -> str:
        return f"received {signal.Signals(self.signum).name}"


class SigtermGuard:
    """Turns SIGTERM into :class:`JobKilled` while a job runs (or the probe waits).

    Once the job is finishing (the run is being closed), a SIGTERM is only
    remembered, so the status write is not cut off half-way; it is re-delivered
    to the previous handler after that handler is back in place, unless the job
    finished (``ikrl.tracking.runs.open_job_run`` then exits 0).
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
