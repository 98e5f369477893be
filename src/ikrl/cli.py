"""The ``ikrl`` command: every workflow job is one subcommand, runnable without Snakemake.

    ikrl evaluate-solver --solver ccd --n-joints 5 --out results/ccd_N5.csv
    ikrl solve-grid --solver ccd --n-joints 5 --out grid.csv
    ikrl ccd-runtime --n-joints 2 5 10 --out runtime.csv
    ikrl table-6-1 --evaluations results/default/evaluation/*/*.csv --config-name default --out table.csv
    ikrl train-sac --variant baseline --n-joints 2 --seed 0 --history h.csv --out policy.pt
    ikrl train-sac --variant latent_4 --latent-table reports/default/table_5_1.csv --n-joints 2 --seed 0 ...
    ikrl train-sac --variant baseline --n-joints 5 --seeds 0 1 2 --history 's{seed}/h.csv' --out 's{seed}/policy.pt'
    ikrl evaluate-policy --checkpoint policy.pt --variant baseline --n-joints 2 --seed 0 --config-name mine --out ev.csv
    ikrl evaluate-policy --checkpoint 's{seed}/policy.pt' --variant baseline --n-joints 5 --seeds 0 1 2 --out 'ev{seed}.csv'
    ikrl figure {ccd-sweeps,min-distance,training-curves,inference,...} ...
    ikrl figure batch --specs '[{"kind": "inference", "trajectory": "t.csv", "out": "a.png"}, ...]'
    ikrl figure batch --spec-file specs.json         # the same list in a file (ikrl.figure_specs)
    ikrl mlflow-cleanup [--apply]      # RUNNING runs whose process is gone -> FAILED
    ikrl job-times results/default/benchmarks [--csv]   # per-rule job times of a run

With ``--job JSON`` (what the workflow's rules pass: experiment, config name, rule,
wildcards) the command is also one MLflow run: the parsed arguments become its
params, its results its metrics and its output files its artifacts. Outputs are
written atomically, so a failed job leaves nothing that looks complete.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from threadpoolctl import threadpool_limits

from ikrl.arguments import UsageError, check_files_beside, check_locations, int_at_least, real_in
from ikrl.env import EnvRules
from ikrl.io import all_or_nothing, read_table, write_csv
from ikrl.latent.kinds import LATENT_KINDS
from ikrl.solvers import SOLVERS
from ikrl.stats import MIN_RESAMPLES
from ikrl.variants import POLICY_VARIANTS

POSITIVE, NON_NEGATIVE = int_at_least(1), int_at_least(0)
RESAMPLES = int_at_least(MIN_RESAMPLES)

_log = logging.getLogger("ikrl")


# ----------------------------------------------------------------------------- commands
# Each takes the parsed arguments and a run to log to, writes its output, and returns it.


def _evaluation_config_name(args: argparse.Namespace) -> str:
    """The config an evaluation is made for: the workflow's ``--job`` names it (its ``config_name``), or
    ``--config-name`` by hand (both: they must agree); neither: ``ikrl.evaluate.UNNAMED_CONFIG``."""
    from ikrl.evaluate import UNNAMED_CONFIG

    job = None
    if args.job:
        try:
            job = json.loads(args.job)["config_name"]
        except (json.JSONDecodeError, KeyError, TypeError):
            job = None  # the job's run refuses a malformed --job, naming what it lacks
    if job is not None and args.config_name is not None and str(job) != args.config_name:
        raise UsageError(f"--config-name {args.config_name!r} contradicts the --job's config_name {job!r}")
    name = args.config_name if args.config_name is not None else UNNAMED_CONFIG if job is None else str(job)
    if not name.strip():
        raise UsageError("--config-name must not be empty")
    return name


def _write_evaluation(evaluation, args: argparse.Namespace, variant: str, source: str, origin, run) -> Path:
    """The per-target table, keyed by the run it belongs to, what made it and where it came from
    (``ikrl.evaluate.evaluation_table``)."""
    from ikrl.evaluate import evaluation_table

    frame = evaluation_table(
        evaluation, variant=variant, n_joints=args.n_joints, seed=args.seed, source=source,
        segment_length=args.segment_length, epsilon=args.epsilon, n_time_steps=args.n_time_steps, origin=origin,
    )  # fmt: skip
    out = write_csv(frame, args.out)
    run.log_metrics({"solved_ratio": evaluation.solved_ratio, "mean_min_distance": evaluation.mean_min_distance})
    run.log_artifact(out)
    return out


def cmd_evaluate_solver(args: argparse.Namespace, run) -> Path:
    from ikrl.evaluate import Origin, check_grid_memory, evaluate_policy
    from ikrl.solvers import SolverPolicy

    origin = Origin(config_name=_evaluation_config_name(args))  # nothing trained
    check_grid_memory(args.n_joints, args.grid_size)
    policy = SolverPolicy(args.solver, args.n_joints, segment_length=args.segment_length)
    evaluation = evaluate_policy(
        policy,
        args.n_joints,
        segment_length=args.segment_length,
        grid_size=args.grid_size,
        n_time_steps=args.n_time_steps,
        epsilon=args.epsilon,
        env_kwargs={"bonus": args.bonus, "normalize": args.normalize},
    )
    return _write_evaluation(evaluation, args, args.solver, "solver", origin, run)


def cmd_solve_grid(args: argparse.Namespace, run) -> Path:
    from ikrl.evaluate import check_grid_memory, solve_grid

    check_grid_memory(args.n_joints, args.grid_size)
    frame = solve_grid(
        args.solver,
        args.n_joints,
        segment_length=args.segment_length,
        grid_size=args.grid_size,
        budget_factor=args.budget_factor,
        epsilon=args.epsilon,
    )
    out = write_csv(frame, args.out)
    run.log_metrics({"solved_ratio": frame["solved"].mean(), "mean_iterations": frame["iterations"].mean()})
    run.log_artifact(out)
    return out


def cmd_ccd_runtime(args: argparse.Namespace, run) -> Path:
    from ikrl.evaluate import ccd_runtime

    if repeated := sorted({n for n in args.n_joints if args.n_joints.count(n) > 1}):
        raise ValueError(f"--n-joints repeats N = {repeated}: each N is timed once (its rows would count twice)")
    frame = ccd_runtime(
        args.n_joints, n_targets=args.n_targets, seed=args.seed, budget_factor=args.budget_factor, epsilon=args.epsilon
    )
    out = write_csv(frame, args.out)
    means = frame.groupby("n_joints")["seconds"].mean()
    run.log_metrics({f"mean_seconds_N{n}": value for n, value in means.items()})
    run.log_artifact(out)
    return out


def _env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The environment's rules from their flags (``ikrl.env.EnvRules``), in its order."""
    return {rule.name: getattr(args, rule.name) for rule in dataclasses.fields(EnvRules)}


def _actor_factory(args: argparse.Namespace, run):
    """None for the plain actor; else the frozen-model actor of the variant, its checkpoint checked now."""
    from ikrl.sac import frozen_model_actor_factory
    from ikrl.variants import policy_variant, selected_checkpoint

    variant = policy_variant(args.variant)
    if not variant.uses_latent_model:
        if args.latent_table or args.latent_checkpoint:
            raise ValueError(
                f"SAC variant {variant.name!r} uses no latent model; drop --latent-table/--latent-checkpoint"
            )
        return None
    assert variant.latent_kind is not None  # what uses_latent_model says
    if bool(args.latent_table) == bool(args.latent_checkpoint):
        raise ValueError(f"SAC variant {variant.name!r} needs exactly one of --latent-table and --latent-checkpoint")
    checkpoint = args.latent_checkpoint or selected_checkpoint(args.latent_table, variant, args.n_joints)
    make_actor = frozen_model_actor_factory(
        checkpoint,
        kind=variant.latent_kind,
        n_joints=args.n_joints,
        latent_dim=variant.latent_dim,
        position_scale=args.segment_length * args.n_joints,  # the arm's reach
        segment_length=args.segment_length,
    )
    run.log_params({"latent_checkpoint_used": checkpoint})
    return make_actor


def _json_flag(text: str, flag: str) -> dict[str, Any]:
    """A flag's JSON object; ValueError naming the flag on a syntax error or a non-object."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"{flag}: not valid JSON ({error})") from None
    if not isinstance(value, dict):
        raise ValueError(f"{flag} must be a JSON object, got {text!r}")
    return value


def _seed_paths(template: str, seeds: list[int], flag: str) -> list[Path]:
    """One path per seed: ``template`` with ``{seed}`` filled in (needed when there are several seeds)."""
    if len(seeds) > 1 and "{seed}" not in template:
        raise ValueError(f"{flag} {template!r} needs a {{seed}} placeholder for --seeds {' '.join(map(str, seeds))}")
    return [Path(template.replace("{seed}", str(seed))) for seed in seeds]


def _optional_seed_paths(template: str | None, seeds: list[int], flag: str) -> list[Path | None]:
    """``_seed_paths`` of an optional flag: None for every seed where it is not given."""
    return [None] * len(seeds) if template is None else list(_seed_paths(template, seeds, flag))


def _resume_files() -> list[str]:
    """The names of a training job's resume-state files in its output directory (``ikrl.resume``)."""
    from ikrl.resume import RESUME_FILENAME, progress_path

    return [RESUME_FILENAME, progress_path(RESUME_FILENAME).name]


def _attempts_ledger(job: str | None) -> Path | None:
    """Where a workflow training job (``--job``) records its attempts: beside its benchmark file (``ikrl.attempts``)."""
    from ikrl.attempts import ledger_path
    from ikrl.paths import TRAINING_BENCHMARKS, ResultFiles

    if not job:
        return None
    described = json.loads(job)  # already read by the job's MLflow run, which refuses a malformed one
    if described.get("rule") not in TRAINING_BENCHMARKS:
        return None
    files = ResultFiles(described["config_name"])
    return ledger_path(files.training_benchmark(described["rule"], **described.get("wildcards", {})))


def cmd_train_sac(args: argparse.Namespace, run) -> Path:
    """One seed (``--seed``), or every seed of ``--seeds`` as one population (``ikrl.training_jobs``):
    per seed its own checkpoint, history and MLflow run nested under the job's."""
    from ikrl.sac.learning_curve import LearningCurve
    from ikrl.training_jobs import train_sac_job
    from ikrl.validation import check_seeds
    from ikrl.variants import sac_config

    if (args.seed is None) == (args.seeds is None):
        raise ValueError("train-sac needs exactly one of --seed and --seeds")
    config = sac_config(args.variant, _json_flag(args.hyperparameters, "--hyperparameters"))
    run.log_params({"sac_config": json.dumps(config.to_dict(), sort_keys=True)})  # after the variant's overrides
    seeds = check_seeds([args.seed] if args.seeds is None else args.seeds)
    outs, histories = _seed_paths(args.out, seeds, "--out"), _seed_paths(args.history, seeds, "--history")
    check_files_beside(outs[:1], _resume_files())  # the job's resume state: beside the first seed's --out
    curve = None
    if args.learning_curve is not None:
        spec = _json_flag(args.learning_curve, "--learning-curve")  # its errors name the flag
        try:
            curve = LearningCurve.from_dict(spec)
        except (TypeError, ValueError) as error:
            raise ValueError(f"--learning-curve: {error}") from None
    make_actor = _actor_factory(args, run)  # before training: a bad latent checkpoint fails at once
    return train_sac_job(
        config, args.n_joints, seeds, variant=args.variant, outs=outs, histories=histories, run=run,
        env_kwargs=_env_kwargs(args), make_actor=make_actor, checkpoint_interval=args.checkpoint_interval,
        population=args.seeds is not None,  # --seeds, even of one seed: the population trainer
        learning_curve=curve, attempts_ledger=_attempts_ledger(args.job),
    )[-1]  # fmt: skip


def _evaluate_one(args: argparse.Namespace, seed: int, checkpoint: Path, out: Path, angles, trajectory, run) -> Path:
    """Evaluate one seed's checkpoint on the grid; write its evaluation (and visited angles, trajectory)."""
    from ikrl.evaluate import Origin, evaluate_policy, inference_target, rollout, save_visited_angles
    from ikrl.sac.checkpoint import load_checkpoint
    from ikrl.sac.policies import DeterministicPolicy
    from ikrl.variants import policy_variant

    loaded = load_checkpoint(
        checkpoint,
        expected_n_joints=args.n_joints,
        expected_actor=policy_variant(args.variant).actor,
        expected_variant=args.variant,
        expected_segment_length=args.segment_length,
    )
    # the file's hash, its config's budget and what it reached, recorded with the evaluation
    origin = Origin.of_checkpoint(checkpoint, loaded.metadata, _evaluation_config_name(args))
    policy = DeterministicPolicy(loaded.actor)
    env_kwargs = {"bonus": args.bonus, "normalize": args.normalize}
    evaluation = evaluate_policy(
        policy,
        args.n_joints,
        segment_length=args.segment_length,
        grid_size=args.grid_size,
        n_time_steps=args.n_time_steps,
        epsilon=args.epsilon,
        env_kwargs=env_kwargs,
        record_angles=angles is not None,
    )
    written = _write_evaluation(
        evaluation, argparse.Namespace(**{**vars(args), "seed": seed, "out": out}), args.variant, "policy", origin, run
    )
    if angles is not None:
        save_visited_angles(evaluation, angles)
    if trajectory is not None:
        frame = rollout(  # the episode of Fig. 5.7 / 5.8
            policy,
            args.n_joints,
            inference_target(args.n_joints, args.segment_length),
            segment_length=args.segment_length,
            n_time_steps=args.n_time_steps,
            epsilon=args.epsilon,
            env_kwargs=env_kwargs,
        )
        run.log_artifact(write_csv(frame, trajectory))
    return written


def cmd_evaluate_policy(args: argparse.Namespace, run) -> Path:
    """One seed's checkpoint (``--seed``), or every seed of ``--seeds`` in turn (paths with ``{seed}``),
    each with its own MLflow run nested under the job's."""
    from ikrl import tracking
    from ikrl.evaluate import check_grid_memory
    from ikrl.validation import check_seeds

    if (args.seed is None) == (args.seeds is None):
        raise ValueError("evaluate-policy needs exactly one of --seed and --seeds")
    check_grid_memory(args.n_joints, args.grid_size)  # before any checkpoint is loaded
    seeds = check_seeds([args.seed] if args.seeds is None else args.seeds)
    checkpoints = _seed_paths(args.checkpoint, seeds, "--checkpoint")
    outs = _seed_paths(args.out, seeds, "--out")
    visited_angles = _optional_seed_paths(args.visited_angles, seeds, "--visited-angles")
    trajectories = _optional_seed_paths(args.trajectory, seeds, "--trajectory")
    missing = [str(p) for p in checkpoints if not p.exists()]
    if missing:
        raise FileNotFoundError(f"--checkpoint: no such file: {', '.join(missing)}")
    outputs = [path for paths in (outs, visited_angles, trajectories) for path in paths if path is not None]
    with all_or_nothing(outputs):  # a failed job leaves no seed's files (a later seed's checkpoint may be refused)
        if args.seeds is None:
            return _evaluate_one(args, seeds[0], checkpoints[0], outs[0], visited_angles[0], trajectories[0], run)
        with tracking.seed_runs(run, seeds) as (children, _):
            for i, (seed, child) in enumerate(zip(seeds, children)):
                child.log_params({"checkpoint": str(checkpoints[i])})
                out = _evaluate_one(args, seed, checkpoints[i], outs[i], visited_angles[i], trajectories[i], child)
    return out


def cmd_robustness(args: argparse.Namespace, run) -> Path:
    """Trained policies under Table 6.1's protocol and three departures from it, no retraining
    (``ikrl.evaluate.robustness_rows``): a row per (checkpoint, setting), its variant, N and seed read from the
    checkpoint. Every checkpoint is loaded and checked before any is rolled out."""
    import pandas as pd

    from ikrl.evaluate import check_grid_memory, robustness_rows
    from ikrl.sac.checkpoint import load_checkpoint
    from ikrl.sac.policies import DeterministicPolicy

    missing = [path for path in args.checkpoints if not Path(path).exists()]
    if missing:
        raise FileNotFoundError(f"--checkpoints: no such file: {', '.join(missing)}")
    loaded = [load_checkpoint(path, expected_segment_length=args.segment_length) for path in args.checkpoints]
    for path, checkpoint in zip(args.checkpoints, loaded, strict=True):
        if checkpoint.metadata.get("variant") is None:  # the rows are keyed by it: a checkpoint older than the key
            raise ValueError(
                f"--checkpoints: {path} records no variant; retrain it, or evaluate it with evaluate-policy"
            )
        check_grid_memory(checkpoint.n_joints, args.grid_size)
    env_kwargs = {"bonus": args.bonus, "normalize": args.normalize}
    rows = []
    for path, checkpoint in zip(args.checkpoints, loaded, strict=True):
        meta = checkpoint.metadata
        cell = {"variant": meta["variant"], "n_joints": checkpoint.n_joints, "seed": int(meta["seed"])}
        settings = robustness_rows(DeterministicPolicy(checkpoint.actor), checkpoint.n_joints, cell["seed"],
                                   segment_length=args.segment_length, grid_size=args.grid_size,
                                   n_time_steps=args.n_time_steps, epsilon=args.epsilon, env_kwargs=env_kwargs)  # fmt: skip
        rows += [{**cell, **row} for row in settings]
        print(f"{path}: " + ", ".join(f"{row['setting']} {row['solved_ratio']:.2f}" for row in settings), flush=True)
    with all_or_nothing([args.out]):
        out = write_csv(pd.DataFrame(rows), args.out)
    run.log_artifact(out)
    return out


def cmd_table_5_2(args: argparse.Namespace, run) -> Path:
    from ikrl.histories import read_log_probs
    from ikrl.tables import table_5_2

    table = table_5_2(
        read_log_probs(args.histories),
        config_name=args.config_name,
        last_episodes=args.last_episodes,
        confidence=args.confidence,
        n_resamples=args.n_resamples,
        seed=args.seed,
    )
    out = write_csv(table, args.out)
    run.log_artifact(out)
    return out


def _groups(specs: list[str]) -> dict[str, list[str]]:
    """``LABEL=FILE[,FILE...]`` arguments as {label: [files]} (insertion order kept)."""
    groups: dict[str, list[str]] = {}
    for spec in specs:
        label, sep, files = spec.rpartition("=")  # labels may hold "=", file names do not
        if not sep or not files:
            raise ValueError(f"expected LABEL=FILE[,FILE...], got {spec!r}")
        groups.setdefault(label, []).extend(files.split(","))
    return groups


def cmd_make_dataset(args: argparse.Namespace, run) -> Path:
    from ikrl.data import check_memory, generate_dataset, save_dataset

    sizes = {"train": args.train, "val": args.val, "test": args.test}
    check_memory(args.n_joints, sizes, {name: f"--{name}" for name in sizes})  # before any allocation
    dataset = generate_dataset(
        args.n_joints,
        args.mode,
        seed=args.seed,
        target_mode=args.target_mode,
        sizes=sizes,
        std=args.std,
        truncation=args.truncation,
        segment_length=args.segment_length,
    )
    out = save_dataset(args.out, dataset)
    run.log_metrics({"samples": len(dataset.q), "redrawn": dataset.metadata.get("redrawn", 0)})
    return out


def cmd_train_latent(args: argparse.Namespace, run) -> Path:
    """One seed (``--seed``), or every seed of ``--seeds`` as one population (``ikrl.training_jobs``):
    per seed its own best.pt / last.pt (in --out's directory), history and MLflow run nested under the job's."""
    from ikrl.latent import LatentConfig
    from ikrl.training_jobs import train_latent_job
    from ikrl.validation import check_seeds

    if (args.seed is None) == (args.seeds is None):
        raise ValueError("train-latent needs exactly one of --seed and --seeds")
    seeds = check_seeds([args.seed] if args.seeds is None else args.seeds)
    outs, histories = _seed_paths(args.out, seeds, "--out"), _seed_paths(args.history, seeds, "--history")
    check_files_beside(outs, ["last.pt", *_resume_files()])  # a sequential population: a resume state per seed
    config = LatentConfig.thesis(
        args.kind,
        args.n_joints,
        latent_dim=args.latent_dim or None,  # 0 in paths and flags: no latent (supervised)
        loss=args.loss,
        **_json_flag(args.hyperparameters, "--hyperparameters"),
    )
    return train_latent_job(
        config, args.dataset, seeds, outs=outs, histories=histories, run=run,
        checkpoint_interval=args.checkpoint_interval, population=args.seeds is not None, batching=args.batching,
        attempts_ledger=_attempts_ledger(args.job),
    )[-1]  # fmt: skip


def cmd_mlflow_cleanup(args: argparse.Namespace, run) -> None:
    """List (or, with --apply, end as FAILED) RUNNING runs whose process is gone."""
    from ikrl import tracking

    try:
        runs = tracking.orphaned_runs(Path.cwd(), args.experiment or None)
    except tracking.TrackingNotInitialized as error:  # e.g. run outside the project directory
        raise ValueError(f"nothing to clean up: {error}") from None
    verb = "marking FAILED" if args.apply else "would mark FAILED (dry run; --apply to change)"
    for orphan in runs:
        tags = orphan.data.tags
        print(f"{verb}: {orphan.info.run_id} {orphan.info.run_name} "
              f"(pid {tags.get('ikrl.pid')} on {tags.get('ikrl.host')} is gone)")  # fmt: skip
        if args.apply:
            tracking.mark_orphaned(orphan, Path.cwd())
    print(f"{len(runs)} orphaned RUNNING run(s){'' if args.apply or not runs else ' left unchanged'}")
    return None


def cmd_table_5_1(args: argparse.Namespace, run) -> Path:
    from ikrl.latent import select_best
    from ikrl.tables import table_5_1

    table = table_5_1(select_best(args.checkpoints), args.config_name)
    out = write_csv(table, args.out)
    run.log_artifact(out)
    return out


def _panels(specs: list[str]) -> dict[str, dict[str, list[str]]]:
    """``PANEL::CURVE=FILE[,FILE...]`` arguments as {panel: {curve: [files]}}."""
    panels: dict[str, dict[str, list[str]]] = {}
    for spec in specs:
        panel, sep, rest = spec.partition("::")
        if not sep:
            raise ValueError(f"expected PANEL::CURVE=FILE[,FILE...], got {spec!r}")
        for curve, files in _groups([rest]).items():
            panels.setdefault(panel, {}).setdefault(curve, []).extend(files)
    return panels


def cmd_table_6_1(args: argparse.Namespace, run) -> Path:
    from ikrl.tables import read_evaluations, table_6_1

    table = table_6_1(
        read_evaluations(args.evaluations),
        config_name=args.config_name,
        confidence=args.confidence,
        n_resamples=args.n_resamples,
        seed=args.seed,
    )
    outputs = [args.out, *(path for path in (args.markdown, args.summary_figure) if path)]
    with all_or_nothing(outputs):  # the table, its Markdown and its figure, or none of them
        out = write_csv(table, args.out)
        if args.markdown:
            from ikrl.io import atomic_output
            from ikrl.tables import table_6_1_markdown

            with atomic_output(args.markdown) as tmp:
                Path(tmp).write_text(table_6_1_markdown(table))
        if args.summary_figure:
            from ikrl import figures

            summary = figures.solved_ratio_summary(out, args.summary_figure, args.summary_title)
    if args.summary_figure:
        run.log_artifact(summary)
    for row in table.itertuples():
        run.log_metrics(
            {
                f"{row.variant}_N{row.n_joints}_solved_ratio": row.solved_ratio_mean,
                f"{row.variant}_N{row.n_joints}_min_distance": row.min_distance_mean,
            }
        )
    run.log_artifact(out)
    return out


def cmd_publish(args: argparse.Namespace, run) -> Path:
    from ikrl import archive

    stats = {"confidence": args.confidence, "n_resamples": args.n_resamples, "seed": args.seed}
    # Snakemake deletes a directory() output before its job: the committed archive being replaced is no change
    commit = args.commit if args.commit is not None else _commit(exclude=args.out)
    return archive.publish(args.out, config_name=args.config_name, tables=args.tables, evaluations=args.evaluations,
                           histories=args.histories, benchmarks=args.benchmarks, figures=args.figures,
                           analyses=args.analyses, latent_checkpoints=args.latent_checkpoints, stats=stats,
                           commit=commit)  # fmt: skip


def _commit(exclude: str | None = None) -> str:
    from ikrl.tracking import git_commit

    return git_commit(Path.cwd(), exclude)


def cmd_check_archive(args: argparse.Namespace, run) -> None:
    from ikrl.archive import check_archive

    for folder in args.folders:
        check_archive(folder)
    print(f"{len(args.folders)} results archive(s) consistent: {' '.join(args.folders)}")


def cmd_render_docs(args: argparse.Namespace, run) -> None:
    from ikrl.render import render_pages

    changed = render_pages(args.pages, check=args.check)
    if args.check and changed:
        page, blocks = next(iter(changed.items()))
        more = f" (and {len(changed) - 1} more pages)" if len(changed) > 1 else ""
        raise ValueError(f"{page}: {blocks[0]} differs from what its data renders to{more}; run: ikrl render-docs "
                         f"{' '.join(changed)}")  # fmt: skip
    verb = "checked" if args.check else "rendered"
    print(f"{len(args.pages)} page(s) {verb}; {len(changed)} changed: {' '.join(changed)}".rstrip(": "))


def cmd_compare(args: argparse.Namespace, run) -> Path:
    """Each (variant, baseline) pair of ``--pairs`` from a ``per_seed.csv``: per N the difference with its Welch
    interval and verdict (``--out``), and with ``--across-n`` the IQM and probability of improvement over N
    (``ikrl.comparison``). Both tables are computed before either is written."""
    from ikrl import comparison

    def pair(text: str) -> tuple[str, str]:
        variant, colon, baseline = text.partition(":")
        if not (colon and variant and baseline):
            raise ValueError(f"--pairs: {text!r} is not VARIANT:BASELINE")
        return variant, baseline

    pairs = [pair(text) for text in args.pairs]
    rows = read_table(args.per_seed, what="per-seed rows")  # complete: a cut last row is no shorter number
    try:  # what is wrong is in the file (or the pairs asked of it): its name leads the message
        per_n = comparison.per_n_comparison(rows, pairs, args.metric, args.confidence)
        across = None
        if args.across_n:
            settings = (args.metric, args.confidence, args.n_resamples, args.seed)
            across = comparison.across_n_comparison(rows, pairs, *settings)
    except ValueError as error:
        raise ValueError(f"--per-seed {args.per_seed}: {error}") from error
    with all_or_nothing([args.out, *([args.across_n] if args.across_n else [])]):
        out = write_csv(per_n, args.out)
        if across is not None:
            run.log_artifact(write_csv(across, args.across_n))
    run.log_artifact(out)
    return out


def cmd_figure(args: argparse.Namespace, run) -> Path | None:
    """One figure from its flags, or with ``batch`` a list of figure specs (``ikrl.figure_specs``, JSON) in
    one process. Every spec is checked, its input files and output location too, before any is drawn.

    A batch logs each figure as it is written and returns None (nothing left for main to report)."""
    from ikrl import figure_specs

    if args.figure != "batch":
        if args.specs or args.spec_file:
            raise ValueError("--specs and --spec-file are for `ikrl figure batch`")
        if not args.out:
            raise ValueError(f"ikrl figure {args.figure} needs --out")
        spec = _figure_spec_from_flags(args)
        figure_specs.check_spec(spec)
        out = figure_specs.draw(spec)
        run.log_artifact(out)
        return out
    if bool(args.specs) == bool(args.spec_file):
        raise ValueError("ikrl figure batch needs exactly one of --specs JSON and --spec-file FILE")
    if args.specs:
        specs = figure_specs.loads(args.specs, "--specs")
    else:
        specs = figure_specs.loads(Path(args.spec_file).read_text(), f"--spec-file {args.spec_file}")
        run.log_artifact(Path(args.spec_file))  # what this job drew, beside the figures
    for spec in specs:  # all checked before any is drawn: a typo fails before minutes of drawing
        _check_spec_files(spec)
    for out in figure_specs.draw_batch(specs):  # all or nothing: the PNGs appear together, or none
        run.log_artifact(out)
        _log.info("wrote %s", out)
    run.log_metrics({"figures": len(specs)})
    return None


def _check_spec_files(spec) -> None:
    from ikrl import figure_specs
    from ikrl.arguments import check_input_file, check_output_location

    try:
        for field, path in figure_specs.input_files(spec):
            check_input_file(Path(path), field)
        check_output_location(Path(spec["out"]), "out")
    except ValueError as error:
        raise ValueError(f"figure {spec['kind']} -> {spec['out']}: {error}") from None


def _figure_spec_from_flags(args: argparse.Namespace) -> dict[str, Any]:
    """The spec of ``ikrl figure KIND``: the kind's fields from the flags of the same names; ``--group``
    gives ``groups`` (LABEL=FILE[,FILE]) or ``panels`` (PANEL::CURVE=FILE[,FILE])."""
    from ikrl.figure_specs import KINDS

    spec: dict[str, Any] = {"kind": args.figure, "out": args.out}
    for field in KINDS[args.figure].fields:
        value: Any
        if field == "groups":
            value = _groups(args.group)
        elif field == "panels":
            value = _panels(args.group)
        else:
            value = getattr(args, field)
        if value is not None:
            spec[field] = value
    return spec


# ------------------------------------------------------------------------------ parser


def _add_env_args(parser: argparse.ArgumentParser, *names: str) -> None:
    """The environment's flags, all of them or those of ``names``: one per rule of ``ikrl.env.EnvRules``, with
    its default and its bounds; a bool rule is a switch that turns its default around (``--no-normalize``)."""
    group = parser.add_argument_group("environment (Table 9.1)")
    for rule in dataclasses.fields(EnvRules):
        if names and rule.name not in names:
            continue
        name, help = rule.name.replace("_", "-"), rule.metadata["help"]
        if isinstance(rule.default, bool):  # a switch that turns the default around
            switch, action = (f"--no-{name}", "store_false") if rule.default else (f"--{name}", "store_true")
            group.add_argument(switch, dest=rule.name, action=action, help=f"{'off' if rule.default else 'on'}: {help}")
            continue
        if isinstance(rule.default, int):
            at_least = rule.metadata.get("at_least")
            kind = int if at_least is None else int_at_least(at_least)
        else:
            greater_than = rule.metadata.get("greater_than")
            kind = real_in(-math.inf if greater_than is None else float(greater_than))  # finite, above the bound
        group.add_argument(f"--{name}", type=kind, default=rule.default, help=f"{help} (default: {rule.default})")


CONFIG_NAME_HELP = (
    "the config the evaluation is made for, recorded in its file (table-6-1 tabulates one config's); "
    "default: the --job's config_name, else 'unnamed'"
)


def _add_figure_args(sub: argparse.ArgumentParser) -> None:
    """The flags of `ikrl figure`: a figure kind's fields of the same names (ikrl.figure_specs), and batch's."""
    from ikrl.figure_specs import KINDS

    # every registered kind, and batch: several of them in one process (--specs JSON or --spec-file FILE)
    sub.add_argument("figure", choices=(*KINDS, "batch"))
    sub.add_argument("--out", help="output PNG (written atomically); every figure but batch needs it")
    sub.add_argument("--specs", help="batch: a JSON list of figure specs (ikrl.figure_specs)")
    sub.add_argument("--spec-file", help="batch: a JSON file holding that list")
    sub.add_argument("--grid", help="ccd-sweeps: output of solve-grid")
    sub.add_argument("--evaluations", nargs="+", help="min-distance, steps-needed: evaluation CSVs of one (variant, N)")
    sub.add_argument(
        "--group",
        action="append",
        default=[],
        help="one figure by hand: training-curves, angle-histograms: LABEL=FILE[,FILE];"
        " validation-curves, training-comparison: PANEL::CURVE=FILE[,FILE] (a batch spec holds them as JSON)",
    )
    sub.add_argument(
        "--x", default="episode", choices=("episode", "env_steps"), help="training-curves, training-comparison: x axis"
    )
    sub.add_argument("--table", help="solved-ratio: Table 6.1 CSV (reports/table_6_1.csv)")
    sub.add_argument("--histories", nargs="+", help="alpha-loss: training histories")
    sub.add_argument("--trajectory", help="inference, distance-per-step: a trajectory CSV of evaluate-policy")
    sub.add_argument("--title", default="", help="figure title")
    sub.add_argument("--column", default="val_distance", help="validation-curves: the history column to plot")
    sub.add_argument("--n-joints-list", type=POSITIVE, nargs="+", default=[2, 5, 10, 15, 20], help="uniform-ee")
    sub.add_argument("--seed", type=NON_NEGATIVE, default=0, help="uniform-ee, ccd-angle-pairs: sampling seed")
    sub.add_argument("--runtime", help="ccd-runtime: output of ccd-runtime")
    sub.add_argument("--n-joints", type=POSITIVE, help="ccd-trajectory")
    sub.add_argument("--budget-factor", type=POSITIVE, default=20)
    _add_env_args(sub, "segment_length", "epsilon")  # ccd-trajectory, inference, distance-per-step


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ikrl", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, handler: Callable, help: str) -> argparse.ArgumentParser:
        sub = commands.add_parser(name, help=help, description=help)
        sub.set_defaults(handler=handler, inputs=(), outputs=("out",))  # files checked before work (ikrl.arguments)
        sub.add_argument("--out", required=True, help="output file (written atomically)")
        sub.add_argument("--job", help="JSON job description from the workflow: makes this run an MLflow run")
        return sub

    sub = command("evaluate-solver", cmd_evaluate_solver, "evaluate a classical solver as an env policy on the grid")
    sub.add_argument("--solver", required=True, choices=tuple(SOLVERS))
    sub.add_argument("--n-joints", type=POSITIVE, required=True)
    sub.add_argument(
        "--seed", type=NON_NEGATIVE, default=0, help="recorded with the result (solvers are deterministic)"
    )
    sub.add_argument("--grid-size", type=POSITIVE, default=17)
    sub.add_argument("--config-name", help=CONFIG_NAME_HELP)
    _add_env_args(sub)

    sub = command("solve-grid", cmd_solve_grid, "solve every grid target unconstrained from the zero pose")
    sub.add_argument("--solver", required=True, choices=tuple(SOLVERS))
    sub.add_argument("--n-joints", type=POSITIVE, required=True)
    sub.add_argument("--grid-size", type=POSITIVE, default=17)
    sub.add_argument("--budget-factor", type=POSITIVE, default=20, help="iterations = budget factor * N")
    _add_env_args(sub, "segment_length", "epsilon")

    sub = command("ccd-runtime", cmd_ccd_runtime, "time single-target CCD solves per N (Fig. 4.6)")
    sub.add_argument("--n-joints", type=POSITIVE, nargs="+", required=True)
    sub.add_argument("--n-targets", type=POSITIVE, default=200)
    sub.add_argument("--seed", type=NON_NEGATIVE, default=0)
    sub.add_argument("--budget-factor", type=POSITIVE, default=20)
    _add_env_args(sub, "epsilon")

    sub = command(
        "train-sac",
        cmd_train_sac,
        "train SAC for one (variant, N) and one seed or a population of seeds; --out is the checkpoint",
    )
    sub.set_defaults(inputs=("latent_table", "latent_checkpoint"), outputs=("out", "history"))
    sub.add_argument("--variant", required=True, choices=tuple(POLICY_VARIANTS))
    sub.add_argument("--n-joints", type=POSITIVE, required=True)
    sub.add_argument("--seed", type=NON_NEGATIVE, help="one seed (or --seeds)")
    sub.add_argument("--seeds", type=NON_NEGATIVE, nargs="+",
                     help="train these seeds as one population in this process; --out and --history then hold {seed}")  # fmt: skip
    sub.add_argument("--hyperparameters", default="{}", help="JSON of ikrl.sac.SACConfig fields (others: defaults)")
    sub.add_argument("--latent-table", help="latent variants: Table 5.1 (CSV) whose selected checkpoint to freeze")
    sub.add_argument("--latent-checkpoint", help="latent variants: a latent-model checkpoint to freeze instead")
    sub.add_argument("--history", required=True, help="per-episode training history (CSV)")
    sub.add_argument("--checkpoint-interval", type=NON_NEGATIVE, default=0,
                     help="write a resume state (resume.pt beside --out) every this many episodes; 0: never")  # fmt: skip
    sub.add_argument("--learning-curve", metavar="JSON",
                     help='evaluate on the grid while training, e.g. \'{"every": 1000, "grid_size": 17}\' '
                          "(env steps; ikrl.sac.learning_curve): two more history columns")  # fmt: skip
    _add_env_args(sub)

    sub = command("evaluate-policy", cmd_evaluate_policy, "evaluate a trained policy on the grid (Table 6.1)")
    sub.set_defaults(inputs=("checkpoint",), outputs=("out", "visited_angles", "trajectory"))
    sub.add_argument("--checkpoint", required=True)
    sub.add_argument("--variant", required=True, choices=tuple(POLICY_VARIANTS))
    sub.add_argument("--n-joints", type=POSITIVE, required=True)
    sub.add_argument("--seed", type=NON_NEGATIVE, help="the training seed, recorded with the result (or --seeds)")
    sub.add_argument("--seeds", type=NON_NEGATIVE, nargs="+",
                     help="evaluate these seeds' checkpoints in turn; --checkpoint, --out, ... then hold {seed}")  # fmt: skip
    sub.add_argument("--grid-size", type=POSITIVE, default=17)
    sub.add_argument("--visited-angles", help="also write the angles of every visited state (.npy)")
    sub.add_argument("--trajectory", help="also write the episode from (N, 0) to (-N/2, N/2) (CSV)")
    sub.add_argument("--config-name", help=CONFIG_NAME_HELP)
    _add_env_args(sub)

    sub = command("robustness", cmd_robustness,
                  "trained policies at epsilon / 2 and 2 epsilon, and on eq. 4.4 targets from random start poses")  # fmt: skip
    sub.set_defaults(inputs=("checkpoints",), outputs=("out",))
    sub.add_argument("--checkpoints", nargs="+", required=True, help="policy checkpoints (variant, N, seed: their own)")
    sub.add_argument("--grid-size", type=POSITIVE, default=17)
    _add_env_args(sub)

    sub = command("table-5-2", cmd_table_5_2, "policy log-probabilities over the last episodes (Table 5.2)")
    sub.set_defaults(inputs=("histories",), outputs=("out",))
    sub.add_argument("--histories", nargs="+", required=True, help="training histories (CSV)")
    sub.add_argument("--config-name", required=True)
    sub.add_argument("--last-episodes", type=POSITIVE, default=50)
    sub.add_argument("--confidence", type=real_in(0.0, 1.0), default=0.95)
    sub.add_argument("--n-resamples", type=RESAMPLES, default=10_000)
    sub.add_argument("--seed", type=NON_NEGATIVE, default=0, help="seed of the bootstrap")

    sub = command("make-dataset", cmd_make_dataset, "generate a latent-model dataset (.npz with metadata)")
    sub.add_argument("--n-joints", type=POSITIVE, required=True)
    sub.add_argument("--mode", default="target_gaussian", choices=("uniform", "expert_guided", "target_gaussian"))
    sub.add_argument("--target-mode", choices=("position", "action"))
    sub.add_argument("--seed", type=NON_NEGATIVE, required=True)
    sub.add_argument("--train", type=POSITIVE, default=10_000)
    sub.add_argument("--val", type=POSITIVE, default=2_000)
    sub.add_argument("--test", type=POSITIVE, default=1_000)
    sub.add_argument("--std", type=real_in(0.0), default=0.2)
    sub.add_argument("--truncation", type=real_in(0.0, include_low=True), default=0.0)
    _add_env_args(sub, "segment_length")

    sub = command(
        "train-latent",
        cmd_train_latent,
        "train a VAE or regressor for one seed or a population of seeds; --out is best.pt",
    )
    sub.set_defaults(inputs=("dataset",), outputs=("out", "history"))
    sub.add_argument("--kind", required=True, choices=tuple(LATENT_KINDS))
    sub.add_argument("--n-joints", type=POSITIVE, required=True)
    sub.add_argument("--latent-dim", type=NON_NEGATIVE, default=0, help="VAE latent size; 0 for supervised")
    sub.add_argument("--loss", required=True, choices=("distance", "imitation"))
    sub.add_argument("--seed", type=NON_NEGATIVE, help="one seed (or --seeds)")
    sub.add_argument("--seeds", type=NON_NEGATIVE, nargs="+",
                     help="train these seeds as one population in this process; --out and --history then hold {seed}")  # fmt: skip
    sub.add_argument("--dataset", required=True)
    sub.add_argument("--hyperparameters", default="{}", help="JSON of ikrl.latent.LatentConfig fields")
    sub.add_argument("--history", required=True, help="validation history (CSV)")
    sub.add_argument("--checkpoint-interval", type=NON_NEGATIVE, default=0,
                     help="write a resume state (resume.pt beside --out) every this many epochs; 0: never")  # fmt: skip
    sub.add_argument("--batching", choices=("stacked", "sequential"), default="stacked",
                     help="--seeds: one batched computation (stacked) or seed after seed (sequential)")  # fmt: skip

    sub = command("table-5-1", cmd_table_5_1, "the best checkpoint per latent-model group: Table 5.1")
    sub.set_defaults(inputs=("checkpoints",), outputs=("out",))
    sub.add_argument(
        "--checkpoints", nargs="+", required=True, help="best.pt of every run (selected here across seeds)"
    )
    sub.add_argument("--config-name", required=True)

    sub = command("table-6-1", cmd_table_6_1, "aggregate evaluations over seeds into Table 6.1")
    sub.set_defaults(inputs=("evaluations",), outputs=("out", "summary_figure", "markdown"))
    sub.add_argument("--evaluations", nargs="+", required=True, help="per-run evaluation CSVs")
    sub.add_argument("--config-name", required=True)
    sub.add_argument("--confidence", type=real_in(0.0, 1.0), default=0.95)
    sub.add_argument("--n-resamples", type=RESAMPLES, default=10_000)
    sub.add_argument("--seed", type=NON_NEGATIVE, default=0, help="seed of the bootstrap")
    sub.add_argument("--summary-figure", help="also draw the solved ratio vs N of the table (PNG)")
    sub.add_argument("--summary-title", default="", help="its title")
    sub.add_argument("--markdown", help="also write the table as Markdown (e.g. for a README)")

    sub = command("publish", cmd_publish, "write a run's results archive (docs/results/<config>/)")
    sub.set_defaults(inputs=("tables", "evaluations", "histories", "figures", "latent_checkpoints"), outputs=())
    sub.add_argument("--config-name", required=True)
    sub.add_argument("--tables", nargs="+", required=True, help="the run's table CSVs, copied as they are")
    sub.add_argument("--evaluations", nargs="+", required=True, help="Table 6.1's per-run evaluation CSVs")
    sub.add_argument("--histories", nargs="*", default=[], help="the SAC runs' training histories")
    sub.add_argument("--benchmarks", help="the run's benchmark folder (results/<config>/benchmarks)")
    sub.add_argument("--figures", nargs="*", default=[], help="the figures the config's page embeds (PNG)")
    sub.add_argument("--analyses", nargs="*", default=[],
                     help="the analyses' CSVs, reports/<config>/analyses/<analysis>/<variant>_N<n>.csv")  # fmt: skip
    sub.add_argument("--latent-checkpoints", nargs="*", default=[],
                     help="every latent model's best.pt: latent_runs.csv, a row per model")  # fmt: skip
    sub.add_argument("--confidence", type=real_in(0.0, 1.0), default=0.95, help="as Table 6.1 was made")
    sub.add_argument("--n-resamples", type=RESAMPLES, default=10_000, help="as Table 6.1 was made")
    sub.add_argument("--seed", type=NON_NEGATIVE, default=0, help="Table 6.1's bootstrap seed")
    sub.add_argument("--commit", help="the commit that ran it (default: this working tree's)")

    sub = command("compare", cmd_compare, "a variant against its baseline per N (Welch) and across N (IQM, P(X > Y))")
    sub.set_defaults(inputs=("per_seed",), outputs=("out", "across_n"))
    sub.add_argument("--per-seed", required=True, help="per-seed rows, e.g. docs/results/<config>/per_seed.csv")
    sub.add_argument("--pairs", nargs="+", required=True, help="VARIANT:BASELINE, e.g. latent_4:baseline")
    sub.add_argument("--metric", default="solved_ratio", help="solved_ratio (higher is better) or min_distance")
    sub.add_argument("--across-n", help="also write the across-N table (CSV)")
    sub.add_argument("--confidence", type=real_in(0.0, 1.0), default=0.95)
    sub.add_argument("--n-resamples", type=RESAMPLES, default=10_000, help="the across-N stratified bootstrap's")
    sub.add_argument("--seed", type=NON_NEGATIVE, default=0, help="seed of the across-N bootstrap")

    sub = commands.add_parser(
        "check-archive",
        help="recompute each results archive's Table 6.1 from its per_seed.csv and compare",
        description="Recompute Table 6.1 from a results archive's per_seed.csv (with the statistics' settings in "
        "its run.json) and fail, naming the cell, where table_6_1.csv differs.",
    )
    sub.add_argument("folders", nargs="+", help="e.g. docs/results/default")
    sub.set_defaults(handler=cmd_check_archive, job=None)

    sub = commands.add_parser(
        "render-docs",
        help="render the pages' generated tables from the results archive",
        description="Rewrite the blocks between '<!-- render: KIND FOLDER... -->' and '<!-- end render -->' in "
        "each page from the archive folders they name (ikrl.render); with --check, change nothing and fail where "
        "a page differs from its data. Run from the project root.",
    )
    sub.add_argument("pages", nargs="+", help="Markdown pages, e.g. README.md docs/results/*.md")
    sub.add_argument("--check", action="store_true", help="only check; exit 2 naming a page that differs")
    sub.set_defaults(handler=cmd_render_docs, job=None)

    sub = commands.add_parser(
        "mlflow-cleanup",
        help="find RUNNING MLflow runs whose process is gone (SIGKILL) and mark them FAILED",
        description="List RUNNING runs of this host whose process (tags ikrl.host, ikrl.pid, ikrl.pid_start) "
        "no longer exists; with --apply, end them as FAILED. Uses MLFLOW_TRACKING_URI or ./mlflow.db.",
    )
    sub.set_defaults(handler=cmd_mlflow_cleanup, job=None)
    sub.add_argument(
        "--experiment", action="append", default=[], help="only this experiment (repeatable); default: all"
    )
    sub.add_argument("--apply", action="store_true", help="change the runs (default: only list them)")

    sub = commands.add_parser("check-config", help="check workflow config files as the workflow does, before any job",
                              description="Check workflow config files, merged in order as snakemake --configfile "
                                          "FILE... reads them: YAML syntax, naming the file and line of an error "
                                          "(Snakemake's own message for a broken --configfile names neither), then "
                                          "the schema and the settings it cannot check, naming the key. Run from "
                                          "the project root.")  # fmt: skip
    sub.add_argument("files", nargs="+", help="config files, e.g. config/thesis.yaml config/thesis_n5.yaml")
    sub.set_defaults(handler=cmd_check_config, job=None)
    sub = commands.add_parser("publish-progress", help="write the results archive of a run's cells measured so far",
                              description="Write the results archive (docs/results/<config>/) of the cells a "
                                          "config's run has measured so far, beside the workflow while it runs: "
                                          "Tables 6.1, 5.1 and 5.2 over them, per_seed.csv, the job times, and "
                                          "status.csv, every cell of the grid and whether it is measured "
                                          "(ikrl.progress). Run from the project root; snakemake publish writes "
                                          "the whole archive once the run ends.")  # fmt: skip
    sub.add_argument("--configfile", nargs="+", required=True, help="the run's config files, as it was given them")
    sub.add_argument("--out", help="the archive folder (default: docs/results/<config name>)")
    sub.add_argument("--commit", help="the commit that ran it (default: this working tree's)")
    sub.set_defaults(handler=cmd_publish_progress, job=None)

    # operations tools: read what a run left behind, print for a person (no --out, no MLflow run)
    sub = commands.add_parser(
        "job-times",
        help="per-rule job times and memory of a run, from its benchmark: files",
        description="Per rule: jobs, mean and longest wall seconds, CPU seconds and peak memory, from the "
        "Snakemake benchmark files under a run's results/<config>/benchmarks (ikrl.archive.job_times); the "
        "numbers the SLURM profile's resources are sized from (docs/cluster.md).",
    )
    sub.add_argument("benchmarks", help="a run's benchmark folder, e.g. results/default/benchmarks")
    sub.add_argument("--csv", action="store_true", help="print CSV instead of a Markdown table")
    sub.set_defaults(handler=cmd_job_times, job=None)

    sub = commands.add_parser(
        "figure",
        help="draw thesis figures",
        description="draw one of the thesis's figures, or several in one process (batch)",
    )
    sub.set_defaults(handler=cmd_figure, inputs=("grid", "evaluations", "table", "histories", "trajectory", "runtime",
                                                 "spec_file"), outputs=("out",))  # fmt: skip
    sub.add_argument("--job", help="JSON job description from the workflow: makes this run an MLflow run")
    _add_figure_args(sub)
    return parser


def _version() -> str:
    from ikrl import __version__

    return __version__


CONFIG_SCHEMA = "workflow/schemas/config.schema.yaml"  # from the project root, as the Snakefile reads it


def _workflow_config(files: list[str], *, reused_models: bool = True) -> dict[str, Any]:
    """The files as ``snakemake --configfile FILE...`` reads them (each merged onto those before it), checked as
    the Snakefile checks its config before any job (``ikrl.validation.check_workflow_config``, which fills in the
    schema's defaults): the YAML's syntax (file and line), then unknown keys, wrong types and values at any key;
    with ``reused_models`` False, not whether the latent models it reuses from another config exist yet. From the
    project root."""
    from ikrl.io import load_yaml

    loaded = [load_yaml(path) for path in files]  # every file's syntax before Snakemake's slow import
    for path, content in zip(files, loaded):
        if not isinstance(content, dict):
            raise ValueError(f"config file {path}: not a mapping of keys at its top level")
    from snakemake.utils import update_config

    from ikrl.validation import check_workflow_config

    config: dict[str, Any] = {}
    for content in loaded:
        update_config(config, content)
    if not Path(CONFIG_SCHEMA).is_file():
        raise ValueError(f"no {CONFIG_SCHEMA} here: run ikrl from the project root")
    try:
        check_workflow_config(config, CONFIG_SCHEMA, reused_models=reused_models)
    except ValueError as error:
        raise ValueError(f"{' '.join(files)}: {error}") from None
    return config


def cmd_check_config(args: argparse.Namespace, run) -> None:
    """Check config files as the workflow does before any job (:func:`_workflow_config`)."""
    _workflow_config(args.files)
    print(f"{len(args.files)} config file(s) valid: {' '.join(args.files)}")


def cmd_publish_progress(args: argparse.Namespace, run) -> None:
    from ikrl.archive import STATUS
    from ikrl.progress import publish_progress

    # a run whose latent rows wait for another config's Table 5.1 is read too: those rows are not measured yet
    config = _workflow_config(args.configfile, reused_models=False)
    out = args.out or f"docs/results/{config['name']}"
    commit = args.commit if args.commit is not None else _commit(exclude=out)
    folder = publish_progress(config, out, commit=commit)
    status = read_table(folder / STATUS, what="status table")
    counts = ", ".join(f"{stage} {int(cells['measured'].sum())} of {len(cells)}"
                       for stage, cells in status.groupby("stage", sort=False))  # fmt: skip
    print(f"{folder}: the cells of {config['name']} measured so far ({counts})")


def cmd_job_times(args: argparse.Namespace, run) -> None:
    from ikrl.archive import job_times, job_times_markdown

    folder = Path(args.benchmarks)
    if not folder.is_dir():
        kind = "a file, not a folder" if folder.exists() else "no such folder"
        raise ValueError(f"benchmark folder {folder}: {kind} (a run's results/<config>/benchmarks)")
    table = job_times(folder)
    print(table.to_csv(index=False).rstrip("\n") if args.csv else job_times_markdown(table))


def run_command(args: argparse.Namespace) -> Path:
    """Run a parsed command, inside an MLflow run when ``--job`` was given; its files are checked first."""
    check_locations(args, getattr(args, "inputs", ()), getattr(args, "outputs", ()))
    if not args.job:
        from ikrl.tracking import NoTracking

        return args.handler(args, NoTracking())
    from ikrl import tracking

    params = {key: value for key, value in vars(args).items() if key not in ("job", "handler")}
    with tracking.workflow_job_run(args.job, Path.cwd(), params) as run:
        return args.handler(args, run)


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    args = build_parser().parse_args(argv)
    try:
        # numpy's BLAS on one thread, as torch (the trainers' num_threads): the acting path's small matmuls
        # gain nothing from threads, and where the other cores run other jobs (two Snakemake jobs on two
        # cores) those threads wait for a core at every env step (docs/benchmarks.md, "BLAS threads")
        with threadpool_limits(1, user_api="blas"):
            out = run_command(args)
    except (ValueError, FileNotFoundError) as error:  # user errors: one line, exit 2 (ikrl.arguments)
        print(f"ikrl {args.command}: error: {error}", file=sys.stderr)
        return 2
    if out is not None:
        _log.info("wrote %s", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
