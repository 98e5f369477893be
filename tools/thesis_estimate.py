"""How long the thesis config (config/thesis.yaml) takes: measured per-job costs times the job counts.

Each expensive kind of job is run here in a shortened form at the thesis's settings and
extrapolated linearly to its full length:

* train_sac: one population job (``ikrl.sac.population``: the config's seeds of one job,
  ``sac.seeds_per_job``, batched in one process) with the ``SACConfig`` of config/thesis.yaml
  (Table 9.3, 20 updates per episode) for ``--sac-episodes`` episodes after the warm-up, per actor
  type and N, with a latent model of the right shape (its weights do not change the cost); x 5,000
  episodes. Episodes are timed at full length (400 steps, the policies never succeed): an upper
  bound, trained policies' episodes end earlier. ``--single-seed`` times today's one-seed-per-job
  trainer instead (the estimate before population training).
* train_latent: Table 9.2 (10,000 training samples, batch 2,096) for ``--latent-epochs`` epochs,
  per kind and N, one seed (``train_latent``: what a group's job does per seed with
  ``latent.batching: sequential``, as config/thesis.yaml sets it); the time of 1 + epochs epochs less
  that of 1 epoch, so one-time costs do not count per epoch; x 5,001 (VAE) or 3,001 (supervised)
  epochs per seed.
* make_dataset, evaluate_policy: one full-size job per N (evaluation of a never-succeeding policy:
  the 400-step worst case).
* every job: ``--small-job`` seconds of start-up (interpreter, imports, its MLflow run) on top;
  that is all the cheap jobs (solvers, selections, tables, figures) cost (see
  ``results/<config>/benchmarks``).

The job counts come from ``snakemake -n`` on the thesis config. Wall time on this machine assumes
the jobs pack perfectly onto ``--cores`` cores (a lower bound), and on a cluster with unlimited
nodes the critical path: dataset -> the longest latent run -> selection -> the longest SAC run
-> evaluation -> table.

    python tools/thesis_estimate.py [--cores 2] [--sac-episodes 30] [--latent-epochs 20]

Prints each measured job kind's minutes per job as it goes, then the job counts, core-hours per rule and the wall
hours (this machine, a cluster); writes them with the per-run minutes and the machine's description as JSON
(``--out``, default benchmarks/results/thesis_estimate.json, not committed). An operator's planning step before a
thesis run (docs/cluster.md, docs/benchmarks.md): it measures this machine at the thesis's sizes for minutes and
asks Snakemake for the job counts, so it lives beside the repository's configs, not in the package.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import torch
import yaml
from threadpoolctl import threadpool_limits

from ikrl.archive import machine

ROOT = Path(__file__).resolve().parents[1]
WARMUP_EPISODES = 3  # 3 x 400 steps > start_buffer_size 1,000: updates run from episode 4


def thesis_config() -> dict:
    return yaml.safe_load((ROOT / "config/thesis.yaml").read_text())


def job_counts() -> Counter:
    """Jobs per rule (and per train_sac / train_latent wildcard group) of the thesis config."""
    result = subprocess.run(
        [sys.executable, "-m", "snakemake", "-n", "reports/table_6_1.csv",
         "--configfile", "config/thesis.yaml"],
        cwd=ROOT, capture_output=True, text=True, check=True,
    )  # fmt: skip
    counts: Counter = Counter()
    stats = result.stdout.split("Job stats:", 1)[1].split("total", 1)[0]  # the first job-stats table
    for line in stats.splitlines():
        match = re.match(r"^(\w+)\s+(\d+)$", line.strip())
        if match:
            counts[match.group(1)] = int(match.group(2))
    return counts


def sac_seconds_per_episode(
    actor: str, n_joints: int, hyperparameters: dict, episodes: int, n_seeds: int | None
) -> float:
    """Seconds per episode of one train_sac job at N = ``n_joints`` (``hyperparameters``: the config's SACConfig
    fields of that N): a population of ``n_seeds`` (None: one seed, SACTrainer)."""
    from ikrl.latent.models import CVAE, Regressor
    from ikrl.sac import LatentActor, SACConfig, SACTrainer, SuperActor
    from ikrl.sac.population import PopulationTrainer

    config = SACConfig.from_dict({**hyperparameters, "n_episodes": WARMUP_EPISODES + episodes})
    make = None
    if actor == "latent":
        model = CVAE(n_joints, 4)
        make = lambda obs, n, c: LatentActor.from_model(model, obs, c)  # noqa: E731
    elif actor == "super":
        model = Regressor(n_joints)
        make = lambda obs, n, c: SuperActor.from_model(model, obs, c, float(n))  # noqa: E731
    # a tiny success radius that the untrained policies never reach: full-length episodes
    env = {"epsilon": 1e-9}
    if n_seeds is None:
        trainer = SACTrainer(config, n_joints, seed=0, make_actor=make, env_kwargs=env)
        advance = trainer.run_episode
    else:
        trainer = PopulationTrainer(config, n_joints, list(range(n_seeds)), make_actor=make, env_kwargs=env)
        advance = trainer.advance
    for _ in range(WARMUP_EPISODES):
        advance()
    start = time.perf_counter()
    for _ in range(episodes):
        advance()
    return (time.perf_counter() - start) / episodes


def latent_seconds_per_epoch(kind: str, n_joints: int, hyper: dict, epochs: int, tmp: Path) -> float:
    from ikrl.data import generate_dataset, save_dataset
    from ikrl.latent.config import LatentConfig
    from ikrl.latent.kinds import has_latent_dim
    from ikrl.latent.train import train_latent

    target_mode = "position"
    path = tmp / f"N{n_joints}_{target_mode}.npz"
    if not path.exists():
        save_dataset(path, generate_dataset(n_joints, target_mode=target_mode, seed=0))

    def run(num_epochs: int) -> float:
        config = LatentConfig.thesis(
            kind, n_joints, latent_dim=4 if has_latent_dim(kind) else None, **{**hyper, "num_epochs": num_epochs}
        )
        start = time.perf_counter()
        train_latent(config, path, tmp / f"{kind}_N{n_joints}", seed=0, progress=False)
        return time.perf_counter() - start

    # the difference of 1 + epochs and 1 epoch: one-time costs (the first bfloat16 kernels of a process,
    # loading the dataset, the test evaluation) fall on both runs, not on the per-epoch cost
    run(1)  # warm-up: the first bfloat16 run of a process pays one-time costs that a second does not
    one = run(1)
    return (run(1 + epochs) - one) / epochs


def dataset_seconds(n_joints: int) -> float:
    from ikrl.data import generate_dataset

    start = time.perf_counter()
    generate_dataset(n_joints, target_mode="action", seed=0)  # ACTION labels: the costlier mode
    return time.perf_counter() - start


def evaluation_seconds(n_joints: int, grid_size: int) -> float:
    from ikrl.evaluate import evaluate_policy

    still = lambda obs: np.zeros((len(obs), n_joints), np.float32)  # noqa: E731  never succeeds
    start = time.perf_counter()
    evaluate_policy(still, n_joints, grid_size=grid_size, record_angles=True)
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument("--sac-episodes", type=int, default=30)
    parser.add_argument("--latent-epochs", type=int, default=20)
    parser.add_argument("--small-job", type=float, default=8.0, help="seconds per cheap job (start-up bound)")
    parser.add_argument("--single-seed", action="store_true", help="time one seed per SAC job (before populations)")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/thesis_estimate.json")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)  # jobs run one thread each
    threadpool_limits(1, user_api="blas")  # and numpy's BLAS, as ikrl commands (ikrl.cli.main)

    config = thesis_config()
    latent = config["latent"]
    from ikrl import grid
    from ikrl.variants import POLICY_VARIANTS

    # one entry per train_sac job: (actor type, N, seeds in the job); one per (latent group, N)
    if args.single_seed:
        sac_jobs = [(POLICY_VARIANTS[v].actor, n, 1) for v, n, _ in grid.sac_runs(config)]
    else:
        sac_jobs = [(POLICY_VARIANTS[v].actor, n, len(group)) for v, n, group in grid.sac_jobs(config)]
    latent_runs = [(kind, n) for kind, _, n, _ in grid.latent_groups(config)]

    import tempfile

    per_sac = {}
    for actor, n, size in sorted(set(sac_jobs)):
        hyperparameters = grid.sac_hyperparameters(config, n)  # sac.by_n_joints[N] over sac.hyperparameters
        per_episode = sac_seconds_per_episode(
            actor, n, hyperparameters, args.sac_episodes, None if args.single_seed else size
        )
        per_sac[(actor, n, size)] = per_episode * hyperparameters["n_episodes"]
        print(f"train_sac {actor:8s} N={n:2d} {size:2d} seed(s): {per_sac[(actor, n, size)] / 60:6.1f} min per job",
              flush=True)  # fmt: skip
    per_latent = {}
    with tempfile.TemporaryDirectory() as tmp:
        for kind, n in sorted(set(latent_runs)):
            hyper = latent["hyperparameters"][kind]
            epochs = hyper["num_epochs"]
            per_latent[(kind, n)] = latent_seconds_per_epoch(kind, n, hyper, args.latent_epochs, Path(tmp)) * epochs
            print(f"train_latent {kind:10s} N={n:2d}: {per_latent[(kind, n)] / 60:6.1f} min per run", flush=True)
    ns = sorted({n for _, n, _ in sac_jobs} | {n for _, n in latent_runs})
    per_dataset = {n: dataset_seconds(n) for n in sorted({n for _, n in latent_runs})}
    per_eval = {
        n: evaluation_seconds(n, config["evaluation"]["grid_size"]) for n in sorted({n for _, n, _ in sac_jobs})
    }

    counts = job_counts()
    sac_total = sum(per_sac[job] for job in sac_jobs)
    latent_total = len(latent["seeds"]) * sum(per_latent[run] for run in latent_runs)
    dataset_total = 2 * sum(per_dataset.values())  # a POSITION and an ACTION dataset per N
    eval_total = sum(size * per_eval[n] for _, n, size in sac_jobs)
    # every job pays the start-up (interpreter, imports, MLflow run) on top of its measured work
    small_total = sum(counts.values()) * args.small_job
    total = sac_total + latent_total + dataset_total + eval_total + small_total
    largest_job = max(size for _, _, size in sac_jobs)
    critical = (
        max(per_dataset.values()) + max(per_latent.values()) + 2 * args.small_job + max(per_sac.values())
        + largest_job * max(per_eval.values()) + 2 * args.small_job
    )  # fmt: skip
    summary = {
        "jobs": dict(counts),
        "core_hours": {
            "train_sac": sac_total / 3600, "train_latent": latent_total / 3600, "make_dataset": dataset_total / 3600,
            "evaluate_policy": eval_total / 3600, "other": small_total / 3600, "total": total / 3600,
        },
        "wall_hours_this_machine": total / 3600 / args.cores,
        "wall_hours_cluster_unlimited": critical / 3600,
        "wall_hours_cluster": {
            f"{cores} cores": max(critical, total / cores) / 3600 for cores in (16, 64, 256)
        },  # a lower bound: perfect packing, no queueing
        "per_run_minutes": {
            **{f"train_sac {a} N={n} seeds={size}": s / 60 for (a, n, size), s in per_sac.items()},
            **{f"train_latent {k} N={n}": s / 60 for (k, n), s in per_latent.items()},
        },
        "method": {"sac_episodes_timed": args.sac_episodes, "single_seed": args.single_seed, "latent_epochs_timed": args.latent_epochs,
                   "small_job_seconds": args.small_job, "cores": args.cores, "n_joints": ns},
        "machine": {**machine(), "torch": torch.__version__, "numpy": np.__version__},
    }  # fmt: skip
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=2))
    keys = ("jobs", "core_hours", "wall_hours_this_machine", "wall_hours_cluster_unlimited", "wall_hours_cluster")
    print(json.dumps({k: summary[k] for k in keys}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
