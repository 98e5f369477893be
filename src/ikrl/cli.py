"""The ``ikrl`` command: every workflow job is one subcommand, runnable without Snakemake.

    ikrl evaluate-solver --solver ccd --n-joints 5 --out results/ccd_N5.csv
    ikrl solve-grid --solver ccd --n-joints 5 --out grid.csv
    ikrl ccd-runtime --n-joints 2 5 10 --out runtime.csv
    ikrl table-6-1 --evaluations results/*/evaluation/*/*.csv --out table.csv
    ikrl figure {ccd-sweeps,min-distance,ccd-trajectory,ccd-runtime} ...

With ``--job JSON`` (what the workflow's rules pass: experiment, config name, rule,
wildcards) the command is also one MLflow run: the parsed arguments become its
params, its results its metrics and its output files its artifacts. Outputs are
written atomically, so a failed job leaves nothing that looks complete.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

_log = logging.getLogger("ikrl")


class _NoTracking:
    """Stands in for an MLflow run when a command runs outside the workflow."""

    def log_metrics(self, metrics: Mapping[str, float], step: int | None = None) -> None:
        _log.info("metrics%s: %s", "" if step is None else f" @ {step}", dict(metrics))

    def log_metric_series(self, name: str, values, start_step: int = 0) -> None:
        pass

    def log_artifact(self, path, artifact_path: str | None = None) -> None:
        pass


# ----------------------------------------------------------------------------- commands
# Each takes the parsed arguments and a run to log to, writes its output, and returns it.


def _write_csv(frame, out: str) -> Path:
    from ikrl.io import atomic_output

    with atomic_output(out) as tmp:
        frame.to_csv(tmp, index=False)
    return Path(out)


def cmd_evaluate_solver(args: argparse.Namespace, run) -> Path:
    from ikrl.evaluate import evaluate_policy
    from ikrl.solvers import SolverPolicy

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
    frame = evaluation.to_frame()
    frame.insert(0, "seed", args.seed)
    frame.insert(0, "n_joints", args.n_joints)
    frame.insert(0, "variant", args.solver)
    out = _write_csv(frame, args.out)
    run.log_metrics({"solved_ratio": evaluation.solved_ratio, "mean_min_distance": evaluation.mean_min_distance})
    run.log_artifact(out)
    return out


def cmd_solve_grid(args: argparse.Namespace, run) -> Path:
    from ikrl.evaluate import solve_grid

    frame = solve_grid(
        args.solver,
        args.n_joints,
        segment_length=args.segment_length,
        grid_size=args.grid_size,
        budget_factor=args.budget_factor,
        epsilon=args.epsilon,
    )
    out = _write_csv(frame, args.out)
    run.log_metrics({"solved_ratio": frame["solved"].mean(), "mean_iterations": frame["iterations"].mean()})
    run.log_artifact(out)
    return out


def cmd_ccd_runtime(args: argparse.Namespace, run) -> Path:
    from ikrl.evaluate import ccd_runtime

    frame = ccd_runtime(
        args.n_joints, n_targets=args.n_targets, seed=args.seed, budget_factor=args.budget_factor, epsilon=args.epsilon
    )
    out = _write_csv(frame, args.out)
    means = frame.groupby("n_joints")["seconds"].mean()
    run.log_metrics({f"mean_seconds_N{n}": value for n, value in means.items()})
    run.log_artifact(out)
    return out


def cmd_table_6_1(args: argparse.Namespace, run) -> Path:
    from ikrl.tables import read_evaluations, table_6_1

    table = table_6_1(
        read_evaluations(args.evaluations),
        config_name=args.config_name,
        confidence=args.confidence,
        n_resamples=args.n_resamples,
        seed=args.seed,
    )
    out = _write_csv(table, args.out)
    for row in table.itertuples():
        run.log_metrics(
            {
                f"{row.variant}_N{row.n_joints}_solved_ratio": row.solved_ratio_mean,
                f"{row.variant}_N{row.n_joints}_min_distance": row.min_distance_mean,
            }
        )
    run.log_artifact(out)
    return out


def cmd_figure(args: argparse.Namespace, run) -> Path:
    from ikrl import figures

    if args.figure == "ccd-sweeps":
        out = figures.ccd_sweeps(args.grid, args.out)
    elif args.figure == "min-distance":
        out = figures.min_distance(args.evaluations, args.out)
    elif args.figure == "ccd-runtime":
        out = figures.ccd_runtime(args.runtime, args.out)
    elif args.figure == "ccd-trajectory":
        import numpy as np

        from ikrl.kinematics import segment_lengths
        from ikrl.solvers import ccd_trajectory

        lengths = segment_lengths(args.n_joints, args.segment_length)
        total = lengths.sum()
        target = np.array([-0.5 * total, 0.5 * total])
        trajectory = ccd_trajectory(
            target,
            np.zeros(args.n_joints),
            lengths,
            max_iterations=args.budget_factor * args.n_joints,
            epsilon=args.epsilon,
        )
        out = figures.ccd_trajectory(trajectory.angles, target, lengths, args.epsilon, args.out)
    else:  # argparse restricts the choices; this guards a new figure without a branch
        raise ValueError(f"unknown figure {args.figure!r}")
    run.log_artifact(out)
    return out


# ------------------------------------------------------------------------------ parser


def _add_env_args(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("environment (Table 9.1)")
    group.add_argument("--segment-length", type=float, default=1.0)
    group.add_argument("--n-time-steps", type=int, default=400)
    group.add_argument("--epsilon", type=float, default=0.1)
    group.add_argument("--bonus", type=float, default=0.0)
    group.add_argument("--no-normalize", dest="normalize", action="store_false", help="reward not divided by N")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ikrl", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, handler: Callable, help: str) -> argparse.ArgumentParser:
        sub = commands.add_parser(name, help=help, description=help)
        sub.set_defaults(handler=handler)
        sub.add_argument("--out", required=True, help="output file (written atomically)")
        sub.add_argument("--job", help="JSON job description from the workflow: makes this run an MLflow run")
        return sub

    sub = command("evaluate-solver", cmd_evaluate_solver, "evaluate a classical solver as an env policy on the grid")
    sub.add_argument("--solver", required=True, choices=("ccd", "fabrik", "dls"))
    sub.add_argument("--n-joints", type=int, required=True)
    sub.add_argument("--seed", type=int, default=0, help="recorded with the result (solvers are deterministic)")
    sub.add_argument("--grid-size", type=int, default=17)
    _add_env_args(sub)

    sub = command("solve-grid", cmd_solve_grid, "solve every grid target unconstrained from the zero pose")
    sub.add_argument("--solver", required=True, choices=("ccd", "fabrik", "dls"))
    sub.add_argument("--n-joints", type=int, required=True)
    sub.add_argument("--grid-size", type=int, default=17)
    sub.add_argument("--budget-factor", type=int, default=20, help="iterations = budget factor * N")
    sub.add_argument("--segment-length", type=float, default=1.0)
    sub.add_argument("--epsilon", type=float, default=0.1)

    sub = command("ccd-runtime", cmd_ccd_runtime, "time single-target CCD solves per N (Fig. 4.6)")
    sub.add_argument("--n-joints", type=int, nargs="+", required=True)
    sub.add_argument("--n-targets", type=int, default=200)
    sub.add_argument("--seed", type=int, default=0)
    sub.add_argument("--budget-factor", type=int, default=20)
    sub.add_argument("--epsilon", type=float, default=0.1)

    sub = command("table-6-1", cmd_table_6_1, "aggregate evaluations over seeds into Table 6.1")
    sub.add_argument("--evaluations", nargs="+", required=True, help="per-run evaluation CSVs")
    sub.add_argument("--config-name", required=True)
    sub.add_argument("--confidence", type=float, default=0.95)
    sub.add_argument("--n-resamples", type=int, default=10_000)
    sub.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")

    sub = command("figure", cmd_figure, "draw one of the thesis's figures")
    sub.add_argument("figure", choices=("ccd-sweeps", "min-distance", "ccd-trajectory", "ccd-runtime"))
    sub.add_argument("--grid", help="ccd-sweeps: output of solve-grid")
    sub.add_argument("--evaluations", nargs="+", help="min-distance: evaluation CSVs of one (variant, N)")
    sub.add_argument("--runtime", help="ccd-runtime: output of ccd-runtime")
    sub.add_argument("--n-joints", type=int, help="ccd-trajectory")
    sub.add_argument("--budget-factor", type=int, default=20)
    sub.add_argument("--segment-length", type=float, default=1.0)
    sub.add_argument("--epsilon", type=float, default=0.1)
    return parser


def _version() -> str:
    from ikrl import __version__

    return __version__


def _run_name(rule: str, wildcards: Mapping[str, str]) -> str:
    return "-".join([rule, *(f"{key}={value}" for key, value in wildcards.items())])


def run_command(args: argparse.Namespace) -> Path:
    """Run a parsed command, inside an MLflow run when ``--job`` was given."""
    if not args.job:
        return args.handler(args, _NoTracking())
    from ikrl import tracking

    try:
        job: dict[str, Any] = json.loads(args.job)
        rule, wildcards = job["rule"], job.get("wildcards", {})
        experiment, config_name = job["experiment"], job["config_name"]
    except (json.JSONDecodeError, KeyError, TypeError) as error:
        raise ValueError(f"--job must be a JSON object with experiment, config_name and rule: {error}") from error
    root = Path.cwd()
    tags = {
        "snakemake.rule": rule,
        "config": config_name,
        "git_commit": tracking.git_commit(root),
        **{f"wildcard.{key}": value for key, value in wildcards.items()},
    }
    params = {key: value for key, value in vars(args).items() if key not in ("job", "handler")}
    with tracking.job_run(
        experiment,
        root,
        _run_name(rule, wildcards),
        tags=tags,
        params=params,
        parent_run_id=os.environ.get(tracking.PARENT_RUN_ENV),
    ) as run:
        return args.handler(args, run)


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    args = build_parser().parse_args(argv)
    try:
        out = run_command(args)
    except (ValueError, FileNotFoundError) as error:
        _log.error("%s", error)
        print(f"ikrl {args.command}: error: {error}", file=sys.stderr)
        return 2
    _log.info("wrote %s", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
