"""SAC's actor trained against a perfect myopic critic: can Table 9.3's actor network learn the one-step optimum?

With gamma 0 a perfect critic is the reward itself, Q(s, a) = -|FK(q + a) - target| / N (eq. 4.2), which is
differentiable through the forward kinematics. This script trains SAC's plain actor (``GaussianActor``, Table 9.3's
[128, 128] ReLU, its deterministic output tanh(mean)) by gradient ascent on that reward — SAC's policy step with the
learned critic replaced by the true one, and no entropy term — on the states of its own roll-outs: ``--arms`` arms
from the stretched zero pose to targets drawn by eq. 4.4, each restarted with a new target when it succeeds or
after ``--episode-length`` steps; one Adam step (Table 9.3's actor learning rate) on a batch of ``--batch-size``
of those states per env step of all arms. Then it evaluates the actor on the 17 x 17 grid as Table 6.1 does.

If this actor solves the grid where SAC's does not (`baseline_her_gamma0`, the same actor and objective with a
learned critic), the learned critic is what limits SAC there, not the actor network or the myopic objective.

    python analyses/perfect_critic.py [--n-joints 10 20] [--updates 100000] [--seeds 0] [--out FILE.csv]

Prints, per N and seed, the grid's solved ratio (overall and by quarter of the reach), the mean closest distance
and the share of training episodes solved. ``--out`` (one N) writes them as CSV, a row per seed with the settings
it ran with: rule ``perfect_critic`` (workflow/rules/analyses.smk) writes it for each N where a config trains a
gamma-0 agent on Alg. 1's schedule, with that config's actor and budget (``ikrl.grid.perfect_critic_settings``),
and the results archive carries it (render block ``perfect-critic``). It builds SAC's actor from
``ikrl.sac.policies`` (``GaussianActor``, ``DeterministicPolicy``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from ikrl.evaluate import PolarGrid, evaluate_policy
from ikrl.io import write_csv
from ikrl.kinematics import forward_kinematics, reach, segment_lengths
from ikrl.sac.policies import DeterministicPolicy, GaussianActor


def observation(targets: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """The env's observation (target, end effector, q) as float32."""
    return torch.cat((targets, forward_kinematics(q), q), dim=-1).float()


def train(n_joints: int, updates: int, arms: int, batch_size: int, episode_length: int, lr: float, seed: int,
          hidden: tuple[int, ...] = (128, 128)):  # fmt: skip
    generator = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    actor = GaussianActor(4 + n_joints, n_joints, hidden=hidden)
    optimizer = torch.optim.Adam(actor.parameters(), lr=lr)
    max_radius = float(reach(segment_lengths(n_joints, 1.0)))

    def new_targets(k: int) -> torch.Tensor:  # eq. 4.4: angle ~ U[0, 2 pi), radius ~ U[0, N]
        angle = torch.rand(k, generator=generator, dtype=torch.float64) * 2 * np.pi
        radius = torch.rand(k, generator=generator, dtype=torch.float64) * max_radius
        return torch.stack((radius * torch.cos(angle), radius * torch.sin(angle)), dim=-1)

    targets = new_targets(arms)
    q = torch.zeros((arms, n_joints), dtype=torch.float64)
    age = torch.zeros(arms, dtype=torch.long)
    successes, episodes = 0, 0
    for _ in range(updates):
        obs = observation(targets, q)
        rows = torch.randint(arms, (batch_size,), generator=generator)
        action = actor.deterministic(obs[rows]).double()
        loss = (forward_kinematics(q[rows] + action) - targets[rows]).norm(dim=-1).mean() / n_joints
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        with torch.no_grad():  # every arm takes its step with the updated actor
            q = torch.remainder(q + actor.deterministic(obs).double(), 2 * np.pi)
            age += 1
            solved = (forward_kinematics(q) - targets).norm(dim=-1) <= 0.1
            restart = solved | (age >= episode_length)
            successes, episodes = successes + int(solved.sum()), episodes + int(restart.sum())
            if restart.any():
                k = int(restart.sum())
                targets[restart], q[restart], age[restart] = new_targets(k), 0.0, 0
    return actor, successes / max(episodes, 1)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n-joints", type=int, nargs="+", default=[10, 20])
    parser.add_argument("--updates", type=int, default=100_000, help="Table 9.3's budget: 5,000 episodes x 20")
    parser.add_argument("--batch-size", type=int, default=32, help="Table 9.3")
    parser.add_argument("--lr", type=float, default=5e-4, help="Table 9.3's actor learning rate")
    parser.add_argument("--arms", type=int, default=256)
    parser.add_argument("--episode-length", type=int, default=100)
    parser.add_argument("--grid-size", type=int, default=17)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--actor-hidden", type=int, nargs="+", default=[128, 128], help="Table 9.3's actor widths")
    parser.add_argument("--epsilon", type=float, default=0.1, help="the grid's success radius (Table 9.1)")
    parser.add_argument("--n-time-steps", type=int, default=400, help="the grid's episode length (Table 9.1)")
    parser.add_argument("--out", type=Path, help="write a row per seed as CSV (one --n-joints)")
    args = parser.parse_args(argv)
    if args.out is not None and len(args.n_joints) != 1:
        parser.error(f"--out writes one N's rows; got --n-joints {' '.join(map(str, args.n_joints))}")
    torch.set_num_threads(1)
    rows = []
    for n in args.n_joints:
        for seed in args.seeds:
            start = time.perf_counter()
            actor, train_success = train(n, args.updates, args.arms, args.batch_size, args.episode_length, args.lr,
                                         seed, tuple(args.actor_hidden))  # fmt: skip
            evaluation = evaluate_policy(DeterministicPolicy(actor.eval()), n, grid_size=args.grid_size,
                                         epsilon=args.epsilon, n_time_steps=args.n_time_steps)  # fmt: skip
            radius = np.linalg.norm(PolarGrid.cell_centres(n, args.grid_size).targets, axis=1) / n
            quarter = np.minimum((radius * 4).astype(int), 3)
            by_quarter = [float(evaluation.solved[quarter == k].mean()) for k in range(4)]
            solved, closest = float(evaluation.solved.mean()), float(evaluation.min_distance.mean())
            rows.append({"seed": seed, "solved": solved, **{f"solved_q{k + 1}": v for k, v in enumerate(by_quarter)},
                         "closest": closest, "training_success": train_success, "updates": args.updates,
                         "batch_size": args.batch_size, "lr": args.lr,
                         "actor_hidden": "-".join(map(str, args.actor_hidden))})  # fmt: skip
            print(
                f"N = {n} seed {seed}: grid solved {solved:.2f} (by quarter of the reach "
                + " / ".join(f"{v:.2f}" for v in by_quarter)
                + f"), closest {closest:.3f}; "
                f"training episodes solved {train_success:.2f}; {time.perf_counter() - start:.0f} s",
                flush=True,
            )
    if args.out is not None:
        write_csv(pd.DataFrame(rows), args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
