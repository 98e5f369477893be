"""numpy's BLAS threads in a training job: its default (one thread per core) against one thread, with and
without a busy neighbour (the other job of a 2-core machine).

The training loops act in numpy (``ikrl.sac.numpy_acting``). A population of 10 seeds with a frozen
decoder multiplies (10, 256) by (256, 256) matrices at every env step, large enough for OpenBLAS to
split them over its threads; on a machine whose other cores run other jobs those threads wait for
cores, and every env step pays for it. ``ikrl`` commands therefore run numpy's BLAS on one thread
(``ikrl.cli.main``), as torch already runs (``num_threads`` 1). This measures why: seconds per
episode of one ``PopulationTrainer`` with config/thesis.yaml's SAC hyperparameters (Alg. 1: an
episode of 400 steps, then 20 updates; the policies never succeed, so every episode is full
length), ``--seeds`` seeds, the latent actor (a CVAE of Table 9.2's size, its weights untrained:
they do not change the cost) and the plain actor, N = ``--n-joints``; BLAS threads as numpy starts
them, or limited to one with ``threadpoolctl``; alone, and beside ``--neighbours`` processes that keep
one core each busy (``--neighbours 0``: alone only). ``--episodes`` episodes after 3 warm-up episodes, median of
``--repeats``; ``--hyperparameters`` (SACConfig fields over the thesis config's) and ``--n-time-steps`` (the
episode's length) shrink it to a smoke run.

    python benchmarks/bench_blas_threads.py [--seeds 10] [--n-joints 5] [--episodes 6] [--repeats 2]

Prints a line per (actor, neighbours): seconds per episode with BLAS at its default and on one thread, and the
speed-up; writes the rows with the machine's description as JSON.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch
import yaml
from machine import machine_info
from threadpoolctl import threadpool_info, threadpool_limits

ROOT = Path(__file__).resolve().parents[1]
WARMUP_EPISODES = 3  # 3 x 400 steps > start_buffer_size 1,000: updates run from episode 4


def busy(stop) -> None:
    """A neighbour job: one thread of matrix products until ``stop`` is set."""
    torch.set_num_threads(1)
    with threadpool_limits(1):
        a = np.random.default_rng(0).standard_normal((256, 256), dtype=np.float32)
        while not stop.is_set():
            for _ in range(50):
                a = np.tanh(a @ a)


def seconds_per_episode(
    actor: str, n_joints: int, seeds: int, episodes: int, overrides: dict | None = None, n_time_steps: int = 400
) -> float:
    from ikrl.latent.models import CVAE
    from ikrl.sac import LatentActor, SACConfig
    from ikrl.sac.population import PopulationTrainer

    hyper = yaml.safe_load((ROOT / "config/thesis.yaml").read_text())["sac"]["hyperparameters"]
    config = SACConfig.from_dict({**hyper, **(overrides or {}), "n_episodes": WARMUP_EPISODES + episodes})
    make = None
    if actor == "latent":
        model = CVAE(n_joints, 4)
        make = lambda obs, n, c: LatentActor.from_model(model, obs, c)  # noqa: E731
    env = {"epsilon": 1e-9, "n_time_steps": n_time_steps}  # a success radius never reached: full-length episodes
    trainer = PopulationTrainer(config, n_joints, list(range(seeds)), make_actor=make, env_kwargs=env)
    for _ in range(WARMUP_EPISODES):
        trainer.advance()
    start = time.perf_counter()
    for _ in range(episodes):
        trainer.advance()
    return (time.perf_counter() - start) / episodes


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--n-joints", type=int, default=5)
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--neighbours", type=int, default=max(1, (os.cpu_count() or 2) - 1))
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/blas_threads.json")
    parser.add_argument("--hyperparameters", type=json.loads, default={}, help="JSON of SACConfig fields")
    parser.add_argument("--n-time-steps", type=int, default=400, help="the episode's length (Table 9.1)")
    args = parser.parse_args(argv)
    if min(args.seeds, args.n_joints, args.episodes, args.repeats, args.n_time_steps) < 1 or args.neighbours < 0:
        parser.error("--seeds, --n-joints, --episodes, --repeats and --n-time-steps must be >= 1, --neighbours >= 0")
    measure = dict(n_joints=args.n_joints, seeds=args.seeds, episodes=args.episodes,
                   overrides=args.hyperparameters, n_time_steps=args.n_time_steps)  # fmt: skip
    torch.set_num_threads(1)
    default_threads = [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
    rows = []
    for neighbours in sorted({0, args.neighbours}):
        stop = multiprocessing.Event()
        jobs = [multiprocessing.Process(target=busy, args=(stop,), daemon=True) for _ in range(neighbours)]
        for job in jobs:
            job.start()
        try:
            for actor in ("latent", "gaussian"):
                times: dict[str, list[float]] = {"default": [], "one": []}
                for _ in range(args.repeats):  # alternating, so drifts of the host fall on both
                    times["default"].append(seconds_per_episode(actor, **measure))
                    with threadpool_limits(1, user_api="blas"):
                        times["one"].append(seconds_per_episode(actor, **measure))
                row = {"actor": actor, "neighbours": neighbours, "repeats": times,
                       **{f"{k}_s_per_episode": statistics.median(v) for k, v in times.items()}}  # fmt: skip
                row["one_thread_speedup"] = row["default_s_per_episode"] / row["one_s_per_episode"]
                rows.append(row)
                print(f"{actor:8s} {neighbours} busy neighbour(s): s/episode ({args.seeds} seeds) BLAS default "
                      f"{row['default_s_per_episode']:.3f}, one thread {row['one_s_per_episode']:.3f} "
                      f"({row['one_thread_speedup']:.2f}x)", flush=True)  # fmt: skip
        finally:
            stop.set()
            for job in jobs:
                job.join()
    out = {"machine": machine_info(torch=torch.__version__, numpy=np.__version__, blas_default_threads=default_threads),
           "settings": vars(args) | {"out": str(args.out)}, "rows": rows}  # fmt: skip
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
