"""One SAC population update, eager against torch.compile (inductor, CPU), side by side in one run.

``PopulationAgent.update`` (``ikrl.sac.stacked``): every seed's critic step, policy step, temperature step
and soft target update as batched products. Timed in a ``PopulationTrainer`` built from a config's SAC
hyperparameters (``--config``: the default config's step schedule, an update of 128 transitions every
4 env steps, gamma 0; or config/thesis.yaml's Table 9.3, batch 32, gamma 0.98; ``--hyperparameters``: SACConfig fields over them), ``--seeds`` seeds, at each ``--n-joints``, its buffer
filled by the warm-up (``start_buffer_size`` env steps: 1,000). Per variant the median ms per update over
``--updates`` updates after ``--warmup`` (compilation happens in the warm-up, its seconds reported apart),
and whether two runs of a variant from the same state give the same statistics (run to run):

* ``eager``: the update as ikrl runs it;
* ``compile-update``: ``torch.compile`` of the whole ``update`` method but the two Adam steps (inductor
  fails on ``torch._fused_adam_`` over the parameters' views: "mutating a non-functional tensor with a
  functional tensor"); dynamo breaks the graph there and around the numpy parts (the temperature step);
* ``compile-nets``: ``torch.compile`` of the policy and critic modules only (forward and backward fused
  per network; the optimizers and the loss arithmetic stay eager).

A profile of the eager update (``--profile``) shows where its time goes (torch.profiler, self CPU time
per op). torch and numpy's BLAS run on one thread, as in an ``ikrl`` job.

    python benchmarks/bench_population_update.py [--config config/config.yaml] [--n-joints 2 10 20] [--seeds 3]

Prints a line per (N, variant): ms per update, the speed-up over eager, the warm-up's seconds and whether its runs
agree; writes the rows with the machine's description as JSON.
"""

from __future__ import annotations

import argparse
import copy
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch
import yaml
from machine import machine_info
from threadpoolctl import threadpool_limits

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = ("eager", "compile-update", "compile-nets")


def warmed_trainer(config_path: Path, n_joints: int, seeds: int, overrides: dict | None = None):
    """A PopulationTrainer past its warm-up (the buffer holds its random transitions), and its config."""
    from ikrl.sac import SACConfig
    from ikrl.sac.population import PopulationTrainer

    config_file = yaml.safe_load(config_path.read_text())
    hyper = {**config_file["sac"]["hyperparameters"], **(overrides or {}), "torch_threads": 1, "max_env_steps": 10**9}
    config = SACConfig.from_dict(hyper)
    env_kwargs = {"n_time_steps": config_file["sac"].get("train_n_time_steps") or config_file["env"]["n_time_steps"]}
    trainer = PopulationTrainer(config, n_joints, list(range(seeds)), env_kwargs=env_kwargs)
    torch.set_flush_denormal(True)  # as a training job runs (SACConfig.flush_denormal)
    while trainer.env_steps.min() < config.start_buffer_size:
        trainer.advance()
    return trainer, config


def timed(trainer, batches, variant: str, warmup: int, updates: int) -> dict:
    """ms per update of ``variant`` from a copy of the trainer's state; the statistics of its last update."""
    population = copy.deepcopy(trainer.population)
    active = np.ones(population.n, dtype=bool)
    update = population.update
    if variant == "compile-update":
        for optimizer in (population.actor_optimizer, population.critic_optimizer):
            optimizer.step = torch._dynamo.disable(optimizer.step)  # inductor fails on the fused Adam over views
        update = torch.compile(update)
    elif variant == "compile-nets":
        population.policy = torch.compile(population.policy)
        population.critic = torch.compile(population.critic)
    population.generators = [torch.Generator().manual_seed(s) for s in range(population.n)]
    start = time.perf_counter()
    for i in range(warmup):
        stats = update(batches[i % len(batches)], active)
    warmup_s = time.perf_counter() - start
    times = []
    for i in range(updates):
        start = time.perf_counter()
        stats = update(batches[i % len(batches)], active)
        times.append(time.perf_counter() - start)
    return {"ms": 1000 * statistics.median(times), "warmup_s": warmup_s, "stats": np.asarray(stats).tolist()}


def profile(trainer, config, updates: int) -> str:
    population = copy.deepcopy(trainer.population)
    active = np.ones(population.n, dtype=bool)
    batch = trainer.buffer.sample(config.batch_size, active)
    for _ in range(20):
        population.update(batch, active)
    with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU]) as prof:
        for _ in range(updates):
            population.update(batch, active)
    return prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=15)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=ROOT / "config/config.yaml")
    parser.add_argument("--n-joints", type=int, nargs="+", default=[2, 10, 20])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--updates", type=int, default=300)
    parser.add_argument("--warmup", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    parser.add_argument("--profile", action="store_true", help="print the eager update's profile per N")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/population_update.json")
    parser.add_argument("--hyperparameters", type=json.loads, default={}, help="JSON of SACConfig fields")
    args = parser.parse_args(argv)
    if min(args.seeds, args.updates, args.repeats, *args.n_joints) < 1 or args.warmup < 0:
        parser.error("--n-joints, --seeds, --updates and --repeats must be >= 1, --warmup >= 0")
    torch.set_num_threads(1)
    rows = []
    with threadpool_limits(1, "blas"):
        for n_joints in args.n_joints:
            trainer, config = warmed_trainer(args.config, n_joints, args.seeds, args.hyperparameters)
            if args.profile:
                print(f"N = {n_joints}, eager update:\n{profile(trainer, config, args.updates)}", flush=True)
            active = np.ones(args.seeds, dtype=bool)
            batches = [trainer.buffer.sample(config.batch_size, active) for _ in range(8)]  # the same for all
            runs: dict[str, list[dict]] = {v: [] for v in args.variants}
            for _ in range(args.repeats):  # the variants alternate, so load from other processes hits all alike
                for variant in args.variants:
                    torch._dynamo.reset()
                    runs[variant].append(timed(trainer, batches, variant, args.warmup, args.updates))
            eager_ms = statistics.median(r["ms"] for r in runs["eager"]) if "eager" in runs else float("nan")
            for variant, results in runs.items():
                ms = statistics.median(r["ms"] for r in results)
                same = all(r["stats"] == results[0]["stats"] for r in results)
                rows.append({"n_joints": n_joints, "variant": variant, "ms_per_update": ms,
                             "speedup": eager_ms / ms, "warmup_s": statistics.median(r["warmup_s"] for r in results),
                             "same_run_to_run": same, "ms_repeats": [r["ms"] for r in results]})  # fmt: skip
                print(f"N={n_joints:2d} {variant:15s} {ms:7.3f} ms/update  x{eager_ms / ms:4.2f}  "
                      f"warm-up {rows[-1]['warmup_s']:6.1f} s  run to run: {'same' if same else 'DIFFERENT'}",
                      flush=True)  # fmt: skip
    out = {"machine": machine_info(torch=torch.__version__),
           "settings": {k: str(v) for k, v in vars(args).items()}, "rows": rows}  # fmt: skip
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
