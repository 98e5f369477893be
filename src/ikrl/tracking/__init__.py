"""MLflow tracking for the benchmark: the one package of ikrl that imports mlflow.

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

Three modules, each using only those before it:

* ``store``: the tracking URI (SQLite by default, ``MLFLOW_TRACKING_URI`` otherwise), the server probe, retries
  while SQLite is locked, the schema and the experiment (:func:`init_tracking`);
* ``runs``: a job's run and its seed runs, :class:`NoTracking` for a command run by hand, buffered metrics, and
  the protocols the training loops and the commands log through (:class:`MetricsLogger`, :class:`Run`);
* ``workflow``: the parent run of a workflow invocation, a job's run from its rule's ``--job``, the git commit,
  and runs left RUNNING by a killed process.

The names below are the package's interface; code outside it imports them from ``ikrl.tracking``. mlflow itself
is imported at the first use of the store, so a training loop can import the protocols without it.
"""

from ikrl.tracking.runs import (
    KERNELS_TAG,
    PARENT_RUN_ID_TAG,
    BufferedMetrics,
    JobRun,
    MetricsLogger,
    NoTracking,
    Run,
    flatten_params,
    job_run,
    seed_runs,
)
from ikrl.tracking.store import (
    ARTIFACTS_DIRNAME,
    DB_FILENAME,
    PROBE_SECONDS_ENV,
    JobKilled,
    TrackingNotInitialized,
    TrackingServerUnreachable,
    init_tracking,
    resolve_tracking_uri,
)
from ikrl.tracking.workflow import (
    PARENT_RUN_ENV,
    end_parent_run,
    git_commit,
    mark_orphaned,
    orphaned_runs,
    start_parent_run,
    workflow_job_run,
)

__all__ = [
    "ARTIFACTS_DIRNAME",
    "DB_FILENAME",
    "KERNELS_TAG",
    "PARENT_RUN_ENV",
    "PARENT_RUN_ID_TAG",
    "PROBE_SECONDS_ENV",
    "BufferedMetrics",
    "JobKilled",
    "JobRun",
    "MetricsLogger",
    "NoTracking",
    "Run",
    "TrackingNotInitialized",
    "TrackingServerUnreachable",
    "end_parent_run",
    "flatten_params",
    "git_commit",
    "init_tracking",
    "job_run",
    "mark_orphaned",
    "orphaned_runs",
    "resolve_tracking_uri",
    "seed_runs",
    "start_parent_run",
    "workflow_job_run",
]
