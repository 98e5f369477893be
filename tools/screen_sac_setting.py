"""Screen a SAC setting on targets drawn by eq. 4.4, not on the evaluation grid (tune there, report on the grid).

Trains a config's SAC variant at one N as one population of seeds (``config/config.yaml``'s budget unless another
config is given), once per setting — ``NAME=JSON``, SACConfig fields over the config's hyperparameters, ``ref={}``
for the config as it is — and prints each seed's solved ratio on ``--targets`` targets drawn by eq. 4.4 from their
own generator (seed ``--target-seed``), reached from the stretched zero pose in the env's 400 steps; with
``--grid-size G`` on the G x G polar grid instead (``ikrl.evaluate.evaluate_policy``, Table 6.1's protocol). Each
setting's line also gives the population's training time in wall and CPU seconds (this process's, all threads).
Nothing is written but a JSON of the numbers (default tools/results/screen_sac_setting.json, not committed): a
tuning tool, whose throwaway populations choose what a config then measures; no results page cites a screen.

    python tools/screen_sac_setting.py --n-joints 10 ref={} critic256='{"critic_hidden": [256, 256]}'
    python tools/screen_sac_setting.py --config config/smoke.yaml --n-joints 2 --seeds 0 ref={}   # in seconds
    python tools/screen_sac_setting.py --variant baseline_her_gamma0 --grid-size 9 --n-joints 20 ref={} \
        kin='{"critic_features": "kinematic"}' learned='{"critic_features": "learned"}'

It trains through ``ikrl.sac.population.train_population`` and reads the policies back with
``ikrl.sac.checkpoint.policy_from_checkpoint``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import gymnasium
import numpy as np
import yaml

from ikrl import ENV_ID
from ikrl.evaluate import evaluate_policy
from ikrl.grid import sac_hyperparameters
from ikrl.sac.checkpoint import policy_from_checkpoint
from ikrl.sac.population import train_population
from ikrl.targets import sample_targets
from ikrl.variants import sac_config

ROOT = Path(__file__).resolve().parents[1]


def solved_ratio(checkpoint: Path, n_joints: int, targets: np.ndarray, n_time_steps: int) -> float:
    policy = policy_from_checkpoint(checkpoint)
    envs = gymnasium.make_vec(ENV_ID, num_envs=len(targets), vectorization_mode="vector_entry_point",
                              n_joints=n_joints, n_time_steps=n_time_steps)  # fmt: skip
    try:
        obs, _ = envs.reset(options={"target": targets, "angles": np.zeros((len(targets), n_joints))})
        solved, running = np.zeros(len(targets), bool), np.ones(len(targets), bool)
        for _ in range(n_time_steps):
            obs, _, terminated, truncated, _ = envs.step(policy(obs))
            solved |= running & terminated
            running &= ~(terminated | truncated)
            if not running.any():
                break
    finally:
        envs.close()
    return float(solved.mean())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("settings", nargs="+", help="NAME=JSON: SACConfig fields over the config's")
    parser.add_argument("--config", type=Path, default=ROOT / "config/config.yaml")
    parser.add_argument("--variant", default="baseline_her")
    parser.add_argument("--n-joints", type=int, default=10)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--targets", type=int, default=289)
    parser.add_argument("--target-seed", type=int, default=999)
    parser.add_argument("--grid-size", type=int, default=None, help="score on this polar grid, not eq. 4.4 targets")
    parser.add_argument("--out", type=Path, default=ROOT / "tools/results/screen_sac_setting.json")
    args = parser.parse_args(argv)
    settings = {}
    for setting in args.settings:
        name, sep, overrides = setting.partition("=")
        try:
            settings[name] = json.loads(overrides or "{}") if sep and name else None
        except json.JSONDecodeError as error:
            parser.error(f"setting {setting!r}: its JSON does not parse ({error})")
        if not isinstance(settings[name], dict):
            parser.error(f"setting {setting!r} is not NAME=JSON of SACConfig fields, e.g. ref={{}}")
    config = yaml.safe_load(args.config.read_text())
    env_kwargs = {"n_time_steps": config["sac"].get("train_n_time_steps", config["env"]["n_time_steps"])}
    targets = sample_targets(np.random.default_rng(args.target_seed), args.targets, float(args.n_joints))
    results = {}
    for name, overrides in settings.items():
        sac = sac_config(args.variant, {**sac_hyperparameters(config, args.n_joints), **overrides})
        start, start_cpu = time.perf_counter(), time.process_time()
        with tempfile.TemporaryDirectory() as tmp:
            checkpoints = [Path(tmp) / f"seed{s}.pt" for s in args.seeds]
            train_population(sac, args.n_joints, args.seeds, env_kwargs=env_kwargs, checkpoints=checkpoints)
            seconds, cpu_seconds = time.perf_counter() - start, time.process_time() - start_cpu
            if args.grid_size is None:
                solved = [solved_ratio(c, args.n_joints, targets, config["env"]["n_time_steps"]) for c in checkpoints]
            else:
                solved = [evaluate_policy(policy_from_checkpoint(c), args.n_joints, grid_size=args.grid_size,
                                          n_time_steps=config["env"]["n_time_steps"]).solved_ratio
                          for c in checkpoints]  # fmt: skip
        results[name] = {
            "overrides": json.dumps(overrides),
            "solved": solved,
            "mean": float(np.mean(solved)),
            "seconds": seconds,
            "cpu_seconds": cpu_seconds,
        }
        scored = (
            f"{args.targets} eq. 4.4 targets"
            if args.grid_size is None
            else f"the {args.grid_size} x {args.grid_size} grid"
        )
        print(f"{name} {json.dumps(overrides)}: solved {np.mean(solved):.3f} ({' '.join(f'{v:.2f}' for v in solved)}) "
              f"on {scored}; trained in {seconds:.0f} s ({cpu_seconds:.0f} CPU s)", flush=True)  # fmt: skip
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"args": {k: str(v) for k, v in vars(args).items()}, "results": results}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
