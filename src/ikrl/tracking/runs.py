"""The runs a command logs to: one workflow job's MLflow run (:func:`job_run`, :class:`JobRun`), its seed runs
(:func:`seed_runs`), the stand-in when a command runs without ``--job`` (:class:`NoTracking`), and buffered
per-episode metrics (:class:`BufferedMetrics`); :class:`MetricsLogger` and :class:`Run` are what the training
loops and the commands may call on any of them.

A job's run ends FINISHED on a normal exit, FAILED on an exception and KILLED on SIGTERM or Ctrl-C
(``ikrl.tracking.store.JobKilled``), the ``error`` tag saying why; every write goes through the store's
retry and is batched.
"""

from __future__ import annotations

import contextlib
import getpass
import logging
import os
import time
from collections.abc import Iterable, Iterator, Mapping
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

from ikrl import kernels
from ikrl.process import process_tags
from ikrl.tracking import store
from ikrl.tracking.store import MAX_PARAM_VALUE, MAX_TAG_VALUE, JobKilled, PathLike, SigtermGuard, truncate

if TYPE_CHECKING:
    from mlflow import MlflowClient

_log = logging.getLogger(__name__)
_command_log = logging.getLogger("ikrl")

T = TypeVar("T")

PARENT_RUN_ID_TAG = "mlflow.parentRunId"  # the tag the MLflow UI nests runs by
KERNELS_TAG = "ikrl.kernel_dispatch"  # "default" or the dispatch variables set, e.g. "MKL_CBWR=COMPATIBLE"

# MLflow's limits (mlflow.utils.validation): larger batches are rejected.
_MAX_PARAMS_PER_BATCH = 100
_MAX_METRICS_PER_BATCH = 1000


# ---------------------------------------------------------------------- protocol


class MetricsLogger(Protocol):
    """What a training loop logs to, one call per episode or validation: a :class:`Run`, or a
    :class:`BufferedMetrics` in front of one."""

    def log_metrics(self, metrics: Mapping[str, float], step: int | None = None) -> None: ...


class Run(MetricsLogger, Protocol):
    """What a command logs to: its job's MLflow run (:class:`JobRun`) or, run by hand, :class:`NoTracking`."""

    def log_metric_rows(self, rows: Iterable[tuple[int, Mapping[str, float]]]) -> None: ...

    def log_metric_series(self, name: str, values: Iterable[float], start_step: int = 0) -> None: ...

    def log_params(self, params: Mapping[str, Any]) -> None: ...

    def set_tag(self, key: str, value: Any) -> None: ...

    def log_artifact(self, path: PathLike, artifact_path: str | None = None) -> None: ...

    def child(
        self, run_name: str, *, tags: Mapping[str, Any] | None = None
    ) -> contextlib.AbstractContextManager[Run]: ...


# ------------------------------------------------------------------------ job run


def flatten_params(params: Mapping[str, Any], prefix: str = "") -> dict[str, str]:
    """Flatten nested mappings to dotted keys with string values fit for MLflow."""
    flat: dict[str, str] = {}
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            flat.update(flatten_params(value, prefix=f"{name}."))
        else:
            flat[name] = truncate(str(value), MAX_PARAM_VALUE)
    return flat


def complete_tags(tags: Mapping[str, Any] | None) -> dict[str, str]:
    """``tags`` fit for MLflow, and what every run carries besides: its user, its process, its kernel dispatch."""
    out = {k: truncate(str(v), MAX_TAG_VALUE) for k, v in (tags or {}).items()}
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
        run_tags = {**inherited, **complete_tags(tags)}
        run_tags[PARENT_RUN_ID_TAG] = self.run_id
        run = store.retry(self._client.create_run, self.experiment_id, run_name=run_name, tags=run_tags)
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
            store.retry(self._client.set_terminated, child.run_id, status="FINISHED")

    def log_metrics(self, metrics: Mapping[str, float], step: int | None = None) -> None:
        """Log several scalar metrics at one step in a single write."""
        from mlflow.entities import Metric

        ts = _now_ms()
        batch = [Metric(k, float(v), ts, step or 0) for k, v in metrics.items()]
        for chunk in _chunks(batch, _MAX_METRICS_PER_BATCH):
            store.retry(self._client.log_batch, self.run_id, metrics=chunk)

    def log_metric_rows(self, rows: Iterable[tuple[int, Mapping[str, float]]]) -> None:
        """Log many steps' metrics at once: ``(step, {name: value})`` pairs, in batched writes."""
        from mlflow.entities import Metric

        ts = _now_ms()
        batch = [Metric(k, float(v), ts, step) for step, metrics in rows for k, v in metrics.items()]
        for chunk in _chunks(batch, _MAX_METRICS_PER_BATCH):
            store.retry(self._client.log_batch, self.run_id, metrics=chunk)

    def log_metric_series(self, name: str, values: Iterable[float], start_step: int = 0) -> None:
        """Log ``values`` as steps ``start_step, start_step + 1, ...`` of one metric."""
        from mlflow.entities import Metric

        ts = _now_ms()
        batch = [Metric(name, float(v), ts, start_step + i) for i, v in enumerate(values)]
        for chunk in _chunks(batch, _MAX_METRICS_PER_BATCH):
            store.retry(self._client.log_batch, self.run_id, metrics=chunk)

    def log_params(self, params: Mapping[str, Any]) -> None:
        """Log more params (nested keys flattened); MLflow params cannot change later."""
        from mlflow.entities import Param

        batch = [Param(k, v) for k, v in flatten_params(params).items()]
        for chunk in _chunks(batch, _MAX_PARAMS_PER_BATCH):
            store.retry(self._client.log_batch, self.run_id, params=chunk)

    def set_tag(self, key: str, value: Any) -> None:
        store.retry(self._client.set_tag, self.run_id, key, truncate(str(value), MAX_TAG_VALUE))

    def log_artifact(self, path: PathLike, artifact_path: str | None = None) -> None:
        """Copy a file (or a directory's contents) into the run's artifacts."""
        path = os.fspath(path)
        if os.path.isdir(path):
            self._client.log_artifacts(self.run_id, path, artifact_path)
        else:
            self._client.log_artifact(self.run_id, path, artifact_path)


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
    and the exception propagates. A SIGTERM that comes while a finished run is
    being closed ends the process with exit code 0. The experiment must exist
    (``ikrl.tracking.init_tracking``); otherwise ``TrackingNotInitialized`` is raised.
    """
    client = store.open_client(project_root)
    exp_id = store.lookup_experiment(client, experiment_name)
    with open_job_run(client, exp_id, run_name, tags, params, parent_run_id) as job:
        yield job


@contextlib.contextmanager
def open_job_run(
    client: MlflowClient,
    exp_id: str,
    run_name: str,
    tags: Mapping[str, Any] | None,
    params: Mapping[str, Any] | None,
    parent_run_id: str | None,
) -> Iterator[JobRun]:
    """:func:`job_run` once the experiment is looked up."""
    run_tags = complete_tags(tags)
    if parent_run_id:
        run_tags[PARENT_RUN_ID_TAG] = parent_run_id
    run = store.retry(client.create_run, exp_id, run_name=run_name, tags=run_tags)
    job = JobRun(client, run.info.run_id, exp_id, run.info.artifact_uri, {**run_tags, "mlflow.runName": run_name})

    guard = SigtermGuard()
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
            store.retry(client.set_terminated, job.run_id, status="FINISHED")
        else:
            _close_run(job, "FAILED", exc)
        raise
    except BaseException as exc:
        guard.finishing = True
        _close_run(job, "FAILED", exc)
        raise
    else:
        guard.finishing = True
        store.retry(client.set_terminated, job.run_id, status="FINISHED")
        if guard.pending is not None:
            # The job's outputs are written and its run says FINISHED: a SIGTERM now stops the process,
            # not the job, so it exits 0 (re-delivered, it would fail a finished job and its outputs).
            _log.warning("SIGTERM after job run %s finished: exiting 0", job.run_id)
            guard.pending = None
            raise SystemExit(0)
    finally:
        guard.restore()


def _close_run(job: JobRun, status: str, exc: BaseException) -> None:
    """Record why the job ended; never mask the job's own exception."""
    try:
        job.set_tag("error", f"{type(exc).__name__}: {exc}")
        store.retry(job._client.set_terminated, job.run_id, status=status)
    except store.TrackingServerLost as gone:  # the job's own error says so already: one line, no traceback
        _log.warning("could not mark MLflow run %s as %s: %s", job.run_id, status, gone)
    except Exception:
        _log.exception("could not mark MLflow run %s as %s", job.run_id, status)


# ------------------------------------- no tracking, buffered metrics, a population's seed runs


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

    def __init__(self, run: Run, every: int = 50) -> None:
        self.run, self.every = run, every
        self.rows: list[tuple[int, dict[str, float]]] = []

    def log_metrics(self, metrics: Mapping[str, float], step: int | None = None) -> None:
        self.rows.append((step or 0, dict(metrics)))
        if len(self.rows) >= self.every:
            self.flush()

    def flush(self) -> None:
        if self.rows:
            self.run.log_metric_rows(self.rows)
            self.rows = []


@contextlib.contextmanager
def seed_runs(run: Run, seeds: list[int]) -> Iterator[tuple[list[Run], list[BufferedMetrics]]]:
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
