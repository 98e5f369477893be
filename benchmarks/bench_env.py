"""Environment throughput: env steps per second of the single and the vector planar-arm env.

Single env: ``gymnasium.make`` (with its default wrappers), random actions, reset when an episode
ends. Vector env: ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")`` with B arms;
its throughput is B x vector steps per second. Each measurement is warmed up, repeated, and the
median reported.

    python benchmarks/bench_env.py [--quick] [--out benchmarks/results/env.json]
    python benchmarks/bench_env.py --n-joints 2 --num-envs 8 --single-steps 20 --vector-steps 2 --repeats 1

Prints env steps per second per (env, N) and writes them with the machine's description as JSON.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np
from machine import machine_info

import ikrl

N_JOINTS = (2, 10, 20)
NUM_ENVS = 1024


def time_single(n_joints: int, steps: int, seed: int = 0) -> float:
    """Steps per second of one wrapped env over ``steps`` random actions."""
    env = gym.make(ikrl.ENV_ID, n_joints=n_joints)
    env.reset(seed=seed)
    # Pre-drawn actions keep the sampler's cost out of the measurement.
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, n_joints)).astype(np.float32)
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    elapsed = time.perf_counter() - start
    env.close()
    return steps / elapsed


def time_vector(n_joints: int, num_envs: int, steps: int, seed: int = 0) -> float:
    """Env steps per second (num_envs x vector steps per second) of the batched env."""
    envs = gym.make_vec(ikrl.ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point", n_joints=n_joints)
    envs.reset(seed=seed)
    actions = np.random.default_rng(seed).uniform(-1, 1, (8, num_envs, n_joints)).astype(np.float32)
    start = time.perf_counter()
    for i in range(steps):
        envs.step(actions[i % len(actions)])  # NEXT_STEP autoreset: no reset call needed
    elapsed = time.perf_counter() - start
    envs.close()
    return num_envs * steps / elapsed


def measure(fn: Callable[..., float], repeats: int, **kwargs: int) -> dict[str, object]:
    fn(**{**kwargs, "steps": max(1, kwargs["steps"] // 10)})  # warm-up: imports, caches, allocations
    rates = [fn(**kwargs) for _ in range(repeats)]
    return {"env_steps_per_s": statistics.median(rates), "repeats_env_steps_per_s": rates}


def machine() -> dict[str, object]:
    return machine_info(gymnasium=gym.__version__)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/env.json"))
    parser.add_argument("--quick", action="store_true", help="fewer steps and repeats (a smoke run)")
    parser.add_argument("--n-joints", type=int, nargs="+", default=list(N_JOINTS))
    parser.add_argument("--num-envs", type=int, default=NUM_ENVS, help="arms of the vector env")
    parser.add_argument("--single-steps", type=int, help="timed steps of the single env (default 20,000, quick 2,000)")
    parser.add_argument("--vector-steps", type=int, help="timed steps of the vector env (default 200, quick 20)")
    parser.add_argument("--repeats", type=int, help="timed runs per measurement (default 5, quick 3)")
    args = parser.parse_args(argv)

    repeats = args.repeats or (3 if args.quick else 5)
    single_steps = args.single_steps or (2_000 if args.quick else 20_000)
    vector_steps = args.vector_steps or (20 if args.quick else 200)
    if min(repeats, single_steps, vector_steps, args.num_envs, *args.n_joints) < 1:
        parser.error("--n-joints, --num-envs, --single-steps, --vector-steps and --repeats must be >= 1")

    results = []
    for n in args.n_joints:
        single = measure(time_single, repeats, n_joints=n, steps=single_steps)
        results.append({"env": "single", "n_joints": n, "num_envs": 1, "steps": single_steps, **single})
        vector = measure(time_vector, repeats, n_joints=n, num_envs=args.num_envs, steps=vector_steps)
        results.append({"env": "vector", "n_joints": n, "num_envs": args.num_envs, "steps": vector_steps, **vector})

    report = {
        "machine": machine(),
        "settings": {"quick": args.quick, "repeats": repeats, "statistic": "median"},
        "results": results,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")

    print(f"{'env':<8}{'N':>4}{'B':>6}{'env steps/s (median)':>24}")
    for row in results:
        print(f"{row['env']:<8}{row['n_joints']:>4}{row['num_envs']:>6}{row['env_steps_per_s']:>24,.0f}")
    print(f"written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
