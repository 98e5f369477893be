"""What a perfect myopic critic would do: the one-step-optimal policy on the evaluation grid.

With gamma 0 SAC's critic learns Q(s, a) = r(s, a), the negative distance after the action (eq. 4.2), and its
policy moves towards argmax_a r(s, a): the action in [-1, 1]^N that brings the end effector closest to the target
in one step. This script rolls that policy out exactly as Table 6.1 evaluates a trained one (the stretched zero
pose, 400 steps, success at distance <= epsilon) on the K x K polar grid, the argmax found numerically (projected
Adam over the action from several random starts, the best kept). If it solves a target, a myopic critic's
objective does not stand in the way there: a gamma-0 agent that misses it has not learned its own optimum.

    python analyses/myopic_optimum.py [--n-joints 5 10 15 20] [--grid-size 17] [--starts 16] [--out FILE.csv]

Prints, per N, the solved ratio over the grid and by the target's distance from the base (quarters of the reach),
the mean steps to success, and the end effector's radius (fraction of the reach) after 1, 2, 3, 5 steps on the
outer quarter's targets. ``--out`` (one N) writes the same as a CSV row with the seed and the settings it ran with:
rule ``myopic_optimum`` (workflow/rules/analyses.smk) writes it for each N where a config trains a gamma-0 agent,
and the results archive carries it (render block ``myopic-optimum``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from ikrl.evaluate import PolarGrid
from ikrl.io import write_csv
from ikrl.kinematics import forward_kinematics, reach, segment_lengths

TRACE_STEPS = (1, 2, 3, 5)
STARTS, ITERATIONS = 16, 150  # the argmax: random starting actions (besides a = 0) and Adam steps per env step


def greedy_action(q: torch.Tensor, targets: torch.Tensor, starts: int, iterations: int, generator) -> torch.Tensor:
    """argmin over a in [-1, 1]^N of |FK(q + a) - target| for each row of q (B, N): projected Adam from
    ``starts`` random actions (and a = 0) per row, the best end point kept."""
    b, n = q.shape
    init = torch.rand((b, starts, n), generator=generator, dtype=q.dtype) * 2.0 - 1.0
    a = torch.cat((torch.zeros((b, 1, n), dtype=q.dtype), init), dim=1).requires_grad_(True)
    optimizer = torch.optim.Adam([a], lr=0.05)
    for _ in range(iterations):
        distance = (forward_kinematics(q[:, None, :] + a) - targets[:, None, :]).norm(dim=-1)
        optimizer.zero_grad()
        distance.sum().backward()
        optimizer.step()
        with torch.no_grad():
            a.clamp_(-1.0, 1.0)
    with torch.no_grad():
        distance = (forward_kinematics(q[:, None, :] + a) - targets[:, None, :]).norm(dim=-1)
        best = distance.argmin(dim=1)
        return a[torch.arange(b), best].detach()


def roll_out(n_joints: int, grid_size: int, epsilon: float, n_time_steps: int, starts: int, iterations: int,
             seed: int) -> dict:  # fmt: skip
    generator = torch.Generator().manual_seed(seed)
    max_radius = reach(segment_lengths(n_joints, 1.0))
    targets_np = PolarGrid.cell_centres(max_radius, grid_size).targets
    targets = torch.from_numpy(targets_np).double()
    radius_fraction = np.linalg.norm(targets_np, axis=1) / max_radius
    quarter = np.minimum((radius_fraction * 4).astype(int), 3)
    q = torch.zeros((len(targets), n_joints), dtype=torch.float64)
    solved_at = np.full(len(targets), -1)
    closest = np.full(len(targets), np.inf)
    trace = {}
    outer = quarter == 3
    for step in range(1, n_time_steps + 1):
        active = torch.from_numpy(solved_at < 0)
        if not active.any():
            break
        a = greedy_action(q[active], targets[active], starts, iterations, generator)
        q[active] = torch.remainder(q[active] + a, 2 * np.pi)
        distance = (forward_kinematics(q) - targets).norm(dim=-1).numpy()
        closest = np.minimum(closest, distance)
        solved_at[(solved_at < 0) & (distance <= epsilon)] = step
        if step in TRACE_STEPS:
            trace[step] = float(np.mean(np.linalg.norm(forward_kinematics(q).numpy()[outer], axis=1)) / max_radius)
    solved = solved_at > 0
    return {
        "n_joints": n_joints,
        "solved_ratio": float(solved.mean()),
        "solved_ratio_by_quarter": [float(solved[quarter == k].mean()) for k in range(4)],
        "mean_closest_distance": float(closest.mean()),
        "closest_distance_by_quarter": [float(closest[quarter == k].mean()) for k in range(4)],
        "mean_steps_to_success": float(solved_at[solved].mean()) if solved.any() else None,
        "max_steps_to_success": int(solved_at[solved].max()) if solved.any() else None,
        "outer_quarter_radius_fraction_after_steps": trace,
    }


def csv_row(result: dict) -> dict:
    """One N's result as flat columns: the solved ratio over the grid and per quarter of the reach (``solved_q1``:
    the nearest), the closest distance, the steps to success, the outer quarter's radius after each traced step."""
    row = {"solved": result["solved_ratio"], "closest": result["mean_closest_distance"],
           "mean_steps": result["mean_steps_to_success"], "max_steps": result["max_steps_to_success"]}  # fmt: skip
    row.update({f"solved_q{k + 1}": v for k, v in enumerate(result["solved_ratio_by_quarter"])})
    row.update({f"outer_r_after_{step}": v for step, v in result["outer_quarter_radius_fraction_after_steps"].items()})
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n-joints", type=int, nargs="+", default=[5, 10, 15, 20])
    parser.add_argument("--grid-size", type=int, default=17)
    parser.add_argument("--epsilon", type=float, default=0.1)
    parser.add_argument("--n-time-steps", type=int, default=400)
    parser.add_argument("--starts", type=int, default=STARTS, help="random starting actions of the argmax per step")
    parser.add_argument("--iterations", type=int, default=ITERATIONS, help="Adam steps of the argmax per env step")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, help="write the numbers as a CSV row (one --n-joints)")
    args = parser.parse_args(argv)
    if args.out is not None and len(args.n_joints) != 1:
        parser.error(f"--out writes one N's row; got --n-joints {' '.join(map(str, args.n_joints))}")
    torch.set_num_threads(1)
    for n in args.n_joints:
        start = time.perf_counter()
        result = roll_out(n, args.grid_size, args.epsilon, args.n_time_steps, args.starts, args.iterations, args.seed)
        quarters = " / ".join(f"{v:.2f}" for v in result["solved_ratio_by_quarter"])
        trace = " / ".join(f"{v:.2f}" for v in result["outer_quarter_radius_fraction_after_steps"].values())
        print(f"N = {n}: solved {result['solved_ratio']:.2f} (by quarter of the reach {quarters}), closest "
              f"{result['mean_closest_distance']:.3f}, steps to success mean {result['mean_steps_to_success']} max "
              f"{result['max_steps_to_success']}; outer quarter's radius after {TRACE_STEPS} steps {trace} "
              f"({time.perf_counter() - start:.0f} s)", flush=True)  # fmt: skip
    if args.out is not None:
        settings = {key: getattr(args, key) for key in ("grid_size", "epsilon", "n_time_steps", "starts", "iterations")}
        write_csv(pd.DataFrame([{"seed": args.seed, **csv_row(result), **settings}]), args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
