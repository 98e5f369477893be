"""Where a trained gamma-0 agent falls short of its objective's optimum: its critic or its actor.

With gamma 0 the critic's target is the reward itself, so a trained critic should give Q(s, a) = r(s, a) (eq. 4.2,
the negative distance after the action / N) and the policy's action should maximise it. This script rolls each
seed's deterministic policy out on the far targets of the evaluation grid (the outer quarter of the reach, the
stretched zero pose), and at every visited state of the first ``--steps`` steps compares the policy's action a_pi
with the one-step optimum a* (``myopic_optimum.greedy_action``):

- the true reward of both: how much the policy gives away per step (r(a*) - r(a_pi), in units of distance);
- the critic's value of both: if Q(a*) > Q(a_pi) the critic knows a better action that the actor did not find
  (the actor falls short); if Q(a*) <= Q(a_pi) the critic ranks the better action lower (the critic falls short);
- the critic's error |min_j Q_j - r| at both actions;
- for a critic with a learned forward model among its features (``critic_features: learned``): the model's error
  |f(s, a) - FK(q + a)| on the end effector at both actions (two more columns).

    python analyses/myopic_gap.py RUN_DIR --n-joints 20 [--seeds 0 1 2] [--steps 20] [--out FILE.csv]

RUN_DIR holds ``N<n>_seed<s>/policy.pt`` of a gamma-0 variant (e.g. ``results/thesis_her/sac/baseline_her_gamma0``).
Prints each number's mean and its value per seed; ``--out`` writes them as CSV (a row per seed, with the
``steps``, ``starts`` and ``iterations`` it ran with). ``--starts`` and ``--iterations`` size the argmax (``myopic_optimum.py``). Rule ``myopic_gap`` (workflow/rules/analyses.smk) runs it
on a config's trained gamma-0 policies. It reads the checkpoint's critic and the actor's policy network
(``ikrl.sac.checkpoint.load_checkpoint``: ``agent.critic.min_q``, ``actor.policy.mean_and_log_std``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch
from far_targets import grid_targets, policy_paths, run_arguments, write_rows
from myopic_optimum import ITERATIONS, STARTS, greedy_action

from ikrl.env import make_observation
from ikrl.kinematics import forward_kinematics
from ikrl.sac.checkpoint import load_checkpoint
from ikrl.sac.critic_features import LearnedNextEndEffector


def reward(q: np.ndarray, action: torch.Tensor, targets: np.ndarray) -> np.ndarray:
    """Eq. 4.2 without bonus (the thesis's 0): the distance after the action over N, negated."""
    return -np.linalg.norm(forward_kinematics(q + action.numpy()) - targets, axis=1) / q.shape[1]


def model_error(critic, obs: torch.Tensor, q: np.ndarray, action: torch.Tensor) -> np.ndarray:
    """|f(s, a) - FK(q + a)|: how far the critic's learned forward model puts the end effector from where the
    action puts it (distance units); the caller asks only of a critic that has one."""
    model = critic.features
    with torch.no_grad():
        predicted = model(obs, action.float())[..., :2].double().numpy()
    return np.linalg.norm(predicted - forward_kinematics(q + action.numpy()), axis=1)


def seed_gap(
    path: Path,
    n_joints: int,
    grid_size: int,
    steps: int,
    generator: torch.Generator,
    epsilon: float = 0.1,
    starts: int = STARTS,
    iterations: int = ITERATIONS,
) -> dict:
    checkpoint = load_checkpoint(path, expected_n_joints=n_joints)
    if checkpoint.config.gamma != 0.0:
        raise ValueError(f"{path}: gamma {checkpoint.config.gamma}; this diagnosis needs a gamma-0 agent")
    actor, critic = checkpoint.actor, checkpoint.agent.critic
    grid, far, _ = grid_targets(n_joints, grid_size)
    targets = grid[far]
    q = np.zeros((len(targets), n_joints))
    rows, running = [], np.ones(len(targets), bool)  # the states before a target is reached
    learned = isinstance(critic.features, LearnedNextEndEffector)
    for _ in range(steps):
        obs = make_observation(targets, forward_kinematics(q), q)
        with torch.no_grad():
            obs_t = torch.from_numpy(obs)
            a_pi = actor.deterministic(obs_t).double()
            _, log_std = actor.policy.mean_and_log_std(obs_t)
        a_star = greedy_action(torch.from_numpy(q), torch.from_numpy(targets), starts, iterations, generator)

        with torch.no_grad():
            q_pi = critic.min_q(obs_t, a_pi.float()).double().numpy()
            q_star = critic.min_q(obs_t, a_star.float()).double().numpy()
        r_pi, r_star = reward(q, a_pi, targets), reward(q, a_star, targets)
        f_pi, f_star = (
            model_error(critic, obs_t, q, a) if learned else np.full(len(q), np.nan) for a in (a_pi, a_star)
        )
        difference = (a_star - a_pi).abs().mean(1).numpy()
        std = log_std.exp().double().mean(1).numpy()
        rows.append(np.stack((r_pi, r_star, q_pi, q_star, difference, std, f_pi, f_star))[:, running])
        q = np.remainder(q + a_pi.numpy(), 2 * np.pi)
        running &= np.linalg.norm(forward_kinematics(q) - targets, axis=1) > epsilon
    r_pi, r_star, q_pi, q_star, difference, std, f_pi, f_star = np.concatenate(rows, axis=1)
    gap = {
        "states": int(r_pi.size),
        "action_difference": float(difference.mean()),  # mean |a* - a_pi| per joint (rad)
        "policy_std": float(std.mean()),  # the policy's std per joint, before the tanh
        "reward_given_away": float(np.mean(r_star - r_pi) * n_joints),  # distance units
        "critic_prefers_optimum": float(np.mean(q_star > q_pi)),
        "critic_value_gap": float(np.mean(q_star - q_pi) * n_joints),
        "critic_error_at_policy": float(np.mean(np.abs(q_pi - r_pi)) * n_joints),
        "critic_error_at_optimum": float(np.mean(np.abs(q_star - r_star)) * n_joints),
        "critic_bias_at_optimum": float(np.mean(q_star - r_star) * n_joints),
    }
    if learned:  # the forward model's error at both actions, distance units
        gap |= {"model_error_at_policy": float(np.mean(f_pi)), "model_error_at_optimum": float(np.mean(f_star))}
    return gap


def main(argv: list[str] | None = None) -> int:
    parser = run_arguments(__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--starts", type=int, default=STARTS, help="random starting actions of the argmax per state")
    parser.add_argument("--iterations", type=int, default=ITERATIONS, help="Adam steps of the argmax per state")
    args = parser.parse_args(argv)
    paths = policy_paths(parser, args)
    torch.set_num_threads(1)
    generator = torch.Generator().manual_seed(0)
    try:
        results = [seed_gap(path, args.n_joints, args.grid_size, args.steps, generator, args.epsilon, args.starts,
                            args.iterations) for path in paths]  # fmt: skip
    except ValueError as error:
        parser.error(str(error))
    for key in results[0]:
        values = [r[key] for r in results]
        print(f"{key:26s} mean {np.mean(values):8.3f}   per seed " + " ".join(f"{v:.3f}" for v in values))
    # the settings travel with the numbers, so a table of them states what they were measured with
    settings = {"steps": args.steps, "starts": args.starts, "iterations": args.iterations}
    write_rows([{**row, **settings} for row in results], args.seeds, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
