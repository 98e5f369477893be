"""What a kinematic critic costs: SAC updates with ``critic_features="kinematic"`` side by side with plain critics.

``SACConfig.critic_features = "kinematic"`` (``ikrl.sac.critic_features``) adds the forward kinematics of the
minibatch's actions (N cosines and sines a transition, for the critic and the policy step) and four inputs to the
critics' first layer. This times ``--updates`` population updates (``PopulationAgent.update`` through
``PopulationTrainer._update``, the training loop's own call) of ``--seeds`` seeds at each ``--n-joints``, on a buffer
filled by the warm-up, for ``config/thesis.yaml``'s setting of ``baseline_her_gamma0`` (Table 9.3: batches of 32,
relabelling, gamma 0) and the default config's (batches of 128), with and without the features. The two settings
alternate within each repeat so that load from other processes hits both alike; median of ``--repeats``. torch and
numpy's BLAS on one thread each, as in an ``ikrl`` job. Updates per second and the ratio are printed.
``--hyperparameters`` (SACConfig fields over both settings, e.g. a smaller ``start_buffer_size``) shrinks it to a
smoke run.

    python benchmarks/bench_critic_features.py [--n-joints 10 20] [--seeds 10] [--updates 500] [--repeats 3]

Writes the rows (N, setting, both updates per second, their ratio) with the machine's description as JSON.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch
from machine import machine_info
from threadpoolctl import threadpool_limits

from ikrl.sac import SACConfig
from ikrl.sac.population import PopulationTrainer
from ikrl.variants import sac_config

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = {"thesis": {}, "default": {"batch_size": 128}}


def updates_per_second(
    n_joints: int, seeds: int, updates: int, batch: dict, features: str, overrides: dict | None = None
) -> float:
    config = sac_config("baseline_her_gamma0", {**SACConfig.thesis(**batch).to_dict(), **(overrides or {})})
    config = config.replace(critic_features=features, torch_threads=1)
    trainer = PopulationTrainer(config, n_joints, list(range(seeds)), env_kwargs={"n_time_steps": 100})
    while trainer.buffer.size.min() <= config.start_buffer_size:  # the warm-up: episodes, no update yet
        trainer.advance()
    active = np.ones(seeds, dtype=bool)
    torch.set_flush_denormal(True)  # as a training job runs (SACConfig.flush_denormal)
    start = time.perf_counter()
    for _ in range(updates):
        trainer._update(active)
    return updates / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-joints", type=int, nargs="+", default=[10, 20])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--updates", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--hyperparameters", type=json.loads, default={}, help="JSON of SACConfig fields")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/critic_features.json")
    args = parser.parse_args(argv)
    if min(args.seeds, args.updates, args.repeats, *args.n_joints) < 1:
        parser.error("--n-joints, --seeds, --updates and --repeats must be >= 1")
    torch.set_num_threads(1)
    rows = []
    with threadpool_limits(1, "blas"):
        for n_joints in args.n_joints:
            for setting, batch in SETTINGS.items():
                times: dict[str, list[float]] = {"none": [], "kinematic": []}
                for _ in range(args.repeats):
                    for features in times:
                        times[features].append(
                            updates_per_second(
                                n_joints, args.seeds, args.updates, batch, features, args.hyperparameters
                            )
                        )
                plain, kinematic = statistics.median(times["none"]), statistics.median(times["kinematic"])
                rows.append({"n_joints": n_joints, "setting": setting, "plain_updates_per_s": plain,
                             "kinematic_updates_per_s": kinematic, "ratio": kinematic / plain})  # fmt: skip
                print(f"N = {n_joints:2d} {setting:7s} ({args.seeds} seeds): plain {plain:6.1f} updates/s, "
                      f"kinematic {kinematic:6.1f} updates/s, ratio {kinematic / plain:.2f}", flush=True)  # fmt: skip
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"machine": machine_info(), "args": {k: str(v) for k, v in vars(args).items()},
                                    "rows": rows}, indent=2))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
