"""One training job of the workflow: one seed, or every seed of a cell as one population.

``train_sac_job`` (rule ``train_sac``, ``ikrl train-sac``) and ``train_latent_job`` (rule ``train_latent``,
``ikrl train-latent``) pick the trainer (``--seed``: ``train_sac`` / ``train_latent``; ``--seeds``, the
workflow's way, even with one seed: the population trainers), keep the job's resume state beside the first seed's outputs, and write each
seed's outputs and MLflow run:

* SAC: ``policy.pt`` (loadable alone by ``policy_from_checkpoint``) and ``history.csv`` per seed;
* latent models: ``best.pt`` / ``last.pt`` in each seed's directory and its ``history.csv``;
* one MLflow run per seed nested under the job's (a population), or the job's run itself (``--seed``),
  with the seed's per-episode / per-epoch metrics, its final metrics and its history as an artifact.

The resume state is deleted once every output is written: a rerun after a failure resumes, a rerun
after success starts over (Snakemake reruns a job only when its outputs are missing or stale).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ikrl import attempts, tracking
from ikrl.histories import latent_history, sac_history
from ikrl.io import all_or_nothing, remove_partial_files, write_csv
from ikrl.resume import discard, resume_path

_log = logging.getLogger("ikrl")


def train_sac_job(
    config,
    n_joints: int,
    seeds: list[int],
    *,
    variant: str,
    outs: list[Path],
    histories: list[Path],
    run,
    env_kwargs: dict[str, Any],
    make_actor: Callable | None = None,
    checkpoint_interval: int = 0,
    population: bool = True,
    learning_curve=None,
    attempts_ledger: Path | None = None,
) -> list[Path]:
    """Train SAC ``variant`` (its ``SACConfig``: ``config``) at ``n_joints`` for ``seeds``; write seed i's
    checkpoint to ``outs[i]`` and history to ``histories[i]``; return the checkpoints. ``population=False``
    (one seed only) trains with ``train_sac`` in the job's own run, else every seed (one too) is a member
    of one ``PopulationTrainer`` with a run of its own: the workflow's trainer, whatever its seed count.
    ``learning_curve``: an ``ikrl.sac.learning_curve.LearningCurve`` (grid evaluations in the histories).
    ``attempts_ledger``: where the job records this attempt's cost (``ikrl.attempts``; None: nowhere)."""
    from ikrl.sac import train_sac
    from ikrl.sac.population import train_population

    _remove_killed_writes(outs)
    resume = resume_path(outs[0].parent)  # beside the outputs, not one of them: survives a rerun
    common: dict[str, Any] = {"env_kwargs": env_kwargs, "make_actor": make_actor, "resume": resume,
              "checkpoint_interval": checkpoint_interval, "on_resume": report_resume(run),
              "learning_curve": learning_curve}  # fmt: skip
    with attempts.recorded(attempts_ledger, resumed=resume.exists()):
        if not population:
            _one_seed(seeds)
            metrics = tracking.BufferedMetrics(run)
            try:
                results = [train_sac(config, n_joints, seeds[0], logger=metrics, **common)]
            finally:
                metrics.flush()  # what was learnt before a failure stays visible in MLflow
            with all_or_nothing([histories[0], outs[0]]):
                _sac_outputs(results[0], variant, n_joints, histories[0], outs[0], run)
        else:
            with tracking.seed_runs(run, seeds) as (children, loggers):
                results = train_population(config, n_joints, seeds, loggers=loggers, **common)
                for logger in loggers:
                    logger.flush()
                with all_or_nothing([*histories, *outs]):  # per job: a failed job leaves no seed's files
                    for result, child, history, out in zip(results, children, histories, outs):
                        _sac_outputs(result, variant, n_joints, history, out, child)
            run.log_metrics({"population_size": len(seeds), "wall_seconds": results[0].wall_seconds})
    discard(resume)
    return outs


def train_latent_job(
    config,
    dataset: Path,
    seeds: list[int],
    *,
    outs: list[Path],
    histories: list[Path],
    run,
    checkpoint_interval: int = 0,
    population: bool = True,
    batching: str = "stacked",
    attempts_ledger: Path | None = None,
) -> list[Path]:
    """Train the latent model of ``config`` (a ``LatentConfig``) on ``dataset`` for ``seeds``; seed i's
    checkpoints go to ``outs[i]``'s directory, its history to ``histories[i]``; return the best checkpoints.
    ``population`` as for ``train_sac_job``; ``batching`` how a population trains
    (``ikrl.latent.population``: stacked, or sequential seed after seed). ``attempts_ledger`` as for
    ``train_sac_job``."""
    from ikrl.latent import train_latent
    from ikrl.latent.population import resume_files, train_latent_population

    _remove_killed_writes(outs)
    out_dirs = [out.parent for out in outs]
    resume = resume_path(out_dirs[0])  # the first seed's directory holds a population's state
    common: dict[str, Any] = {
        "resume": resume,
        "checkpoint_interval": checkpoint_interval,
        "on_resume": report_resume(run),
    }
    # per job, not per seed: a failed job leaves no seed's checkpoints or history (the resume states stay)
    written = [*(d / name for d in out_dirs for name in ("best.pt", "last.pt")), *histories]
    states = [state for state in resume_files(resume, out_dirs, batching if population else "stacked") if state]
    with attempts.recorded(attempts_ledger, resumed=any(state.exists() for state in states)):
        with all_or_nothing(written):
            if not population:
                _one_seed(seeds)
                metrics = tracking.BufferedMetrics(run)
                try:
                    results = [train_latent(config, dataset, out_dirs[0], seed=seeds[0], logger=metrics, **common)]
                finally:
                    metrics.flush()
                _latent_outputs(results[0], config, seeds[0], histories[0], run)
            else:
                with tracking.seed_runs(run, seeds) as (children, loggers):
                    results = train_latent_population(
                        config,
                        dataset,
                        out_dirs,
                        seeds=seeds,
                        loggers=loggers,
                        batching=batching,
                        **{**common, "on_resume": [report_resume(child, job_run=run) for child in children]},
                    )
                    for logger in loggers:
                        logger.flush()
                    for seed, result, child, history in zip(seeds, results, children, histories):
                        _latent_outputs(result, config, seed, history, child)
            # a stacked population's results share one clock; a sequential one's each time their own seed
            seconds = [r.elapsed_seconds for r in results]
            run.log_metrics({"population_size": len(seeds),
                             "wall_seconds": sum(seconds) if batching == "sequential" else seconds[0]})  # fmt: skip
    for state in states:
        discard(state)
    return [Path(result.best_checkpoint) for result in results]


def _remove_killed_writes(outs: list[Path]) -> None:
    """A SIGKILL inside a write (a resume state, a history) leaves its temporary file behind: the rerun
    of the job removes them from its seeds' directories before it starts."""
    for directory in dict.fromkeys(out.parent for out in outs):
        for path in remove_partial_files(directory):
            _log.info("removed %s, the temporary file of a write that was killed", path)


def _one_seed(seeds: list[int]) -> None:
    if len(seeds) != 1:
        raise ValueError(f"a job without population training trains one seed, got {len(seeds)}: {seeds}")


def report_resume(run, job_run=None) -> Callable:
    """on_resume callback: a resumed run says so in the job's log and in its MLflow run (params: from where,
    how much redone). A population seed's resume goes to the seed's own run (``run``), and ``job_run``, the
    job's, is tagged resumed: the seeds of a sequential population resume from states of their own, and an
    MLflow run's params cannot change once logged."""

    def report(info) -> None:
        _log.info("%s", info.describe())
        run.log_params({f"resumed_from_{info.unit}": info.completed,
                        f"{info.unit}s_redone": "unknown" if info.redone is None else info.redone})  # fmt: skip
        for tagged in (run, job_run):
            if tagged is not None:
                tagged.set_tag("resumed", "true")

    return report


def _sac_outputs(result, variant: str, n_joints: int, history_path: Path, out_path: Path, run) -> None:
    """One seed's history CSV (keyed by variant, N, seed), checkpoint and final metrics."""
    history = sac_history(result.history, variant, n_joints, result.seed)
    history_file = write_csv(history, history_path)
    result.save_checkpoint(out_path, variant=variant)
    last = history.tail(20)
    run.log_metrics(
        {
            "final_score_per_step_mean20": float(last["score_per_step"].mean()),
            "final_success_rate_last20": float(last["success"].mean()),
            "env_steps": result.env_steps,
            "updates": result.updates,
            "wall_seconds": result.wall_seconds,
        }
    )
    run.log_artifact(history_file)


def _latent_outputs(result, config, seed: int, history_path: Path, run) -> None:
    """One seed's history CSV (keyed by kind, N, loss, latent dim, seed) and its final metrics."""
    latent_dim = config.latent_dim or 0  # 0 in paths and tables: no latent (supervised)
    history = latent_history(result.history, config.kind, config.n_joints, config.loss, latent_dim, seed)
    run.log_artifact(write_csv(history, history_path))
    run.log_metrics({"best_val_loss": result.best_val_loss, "best_epoch": result.best_epoch,
                     "test_loss": result.test_loss, "test_distance": result.test_distance})  # fmt: skip
