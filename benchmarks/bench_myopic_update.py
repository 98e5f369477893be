"""A myopic critic's shortcut: a gamma-0 SAC update without its pass over s', side by side with the full update.

With gamma 0 the TD target is the reward, so ``PopulationAgent.update`` leaves out the policy's and
the target critics' passes over the next states (``skip_next_state``, on whenever gamma is 0; the
full update computes them and multiplies them by 0, with the same result bit for bit, as
``tests/test_population.py`` checks). This measures what it saves: wall seconds of a
``PopulationTrainer`` run with the default config's SAC hyperparameters (``config/config.yaml``:
the step schedule, an update of 128 transitions every 4 env steps, gamma 0; ``--hyperparameters``: SACConfig
fields over them), ``--seeds`` seeds, ``--steps`` env steps per seed after the warm-up (``start_buffer_size``
env steps: 1,000), for the plain actor and the latent
actor (a CVAE of the default config's size, latent 4, its weights untrained: they do not change the
cost), at each ``--n-joints``. The two settings alternate within each repeat so that load from other
processes hits both alike; median of ``--repeats``. numpy's BLAS and torch on one thread each, as in
an ``ikrl`` job.

    python benchmarks/bench_myopic_update.py [--n-joints 5 10] [--seeds 3] [--steps 4000] [--repeats 3]

Prints a line per (N, actor): seconds with the full update, without s', and the share saved; writes the rows with
the machine's description as JSON.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import torch
import yaml
from machine import machine_info
from threadpoolctl import threadpool_limits

ROOT = Path(__file__).resolve().parents[1]


def seconds(actor: str, n_joints: int, seeds: int, steps: int, skip: bool, overrides: dict | None = None) -> float:
    """Wall seconds of ``steps`` env steps per seed after the warm-up, the shortcut on or off."""
    from ikrl.latent.models import CVAE
    from ikrl.sac import LatentActor, SACConfig
    from ikrl.sac.population import PopulationTrainer

    config_file = yaml.safe_load((ROOT / "config/config.yaml").read_text())
    hyper = config_file["sac"]["hyperparameters"]
    config = SACConfig.from_dict({**hyper, **(overrides or {}), "torch_threads": 1})
    warmup = config.start_buffer_size
    config = config.replace(max_env_steps=warmup + steps)
    if config.gamma != 0.0:
        raise ValueError(f"gamma {config.gamma}: the shortcut is a gamma-0 update's (the default config's)")
    make = None
    if actor == "latent":
        vae = config_file["latent"]["hyperparameters"]["vae"]
        model = CVAE(n_joints, 4, features=vae.get("features", "raw"))
        make = lambda obs, n, c: LatentActor.from_model(model, obs, c)  # noqa: E731
    env_kwargs = {"n_time_steps": config_file["sac"]["train_n_time_steps"]}
    trainer = PopulationTrainer(config, n_joints, list(range(seeds)), make_actor=make, env_kwargs=env_kwargs)
    trainer.population.skip_next_state = skip
    torch.set_flush_denormal(True)  # as a training job runs (SACConfig.flush_denormal)
    while trainer.env_steps.min() < warmup:
        trainer.advance()
    start = time.perf_counter()
    while not trainer.done:
        trainer.advance()
    return time.perf_counter() - start


def measure(args: argparse.Namespace) -> list[dict]:
    """A row per (N, actor): the median seconds of each setting over the repeats, the settings alternating."""
    rows = []
    for n_joints in args.n_joints:
        for actor in ("plain", "latent"):
            times: dict[str, list[float]] = {"full": [], "skip": []}
            for _ in range(args.repeats):
                for name in times:
                    skip = name == "skip"
                    times[name].append(seconds(actor, n_joints, args.seeds, args.steps, skip, args.hyperparameters))
            full, skip = statistics.median(times["full"]), statistics.median(times["skip"])
            rows.append({"n_joints": n_joints, "actor": actor, "full_s": full, "skip_s": skip,
                         "saved": 1 - skip / full, "repeats": times})  # fmt: skip
            print(f"N={n_joints:2d} {actor:6s}: full update {full:6.2f} s, without s' {skip:6.2f} s "
                  f"({100 * (1 - skip / full):.0f} % saved)", flush=True)  # fmt: skip
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-joints", type=int, nargs="+", default=[5, 10])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--hyperparameters", type=json.loads, default={}, help="JSON of SACConfig fields")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/myopic_update.json")
    args = parser.parse_args(argv)
    if min(args.seeds, args.steps, args.repeats, *args.n_joints) < 1:
        parser.error("--n-joints, --seeds, --steps and --repeats must be >= 1")
    torch.set_num_threads(1)
    with threadpool_limits(1, "blas"):
        try:
            rows = measure(args)
        except ValueError as error:  # a setting the shortcut does not apply to (gamma > 0)
            parser.error(str(error))
    out = {"machine": machine_info(torch=torch.__version__), "settings": {k: str(v) for k, v in vars(args).items()},
           "rows": rows}  # fmt: skip
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
