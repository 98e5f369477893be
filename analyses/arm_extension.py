"""How far a trained policy keeps the arm stretched on the far targets of the evaluation grid.

Rolls each seed's deterministic policy out on the 17 x 17 polar grid (Table 6.1's protocol: the
stretched zero pose, 400 steps) and reports, for the targets in the outer quarter of the reach:
the solved ratio, the mean closest distance, and where the closest point was — the end effector's
radius against the target's (radial shortfall) and its angle off the target's — and the end
effector's radius as a fraction of the reach after 5, 20, 50, 100, 200 and 400 steps (an arm that has
ended, solved, counts where it ended). An arm that
folds early and stays folded misses far targets by its radius, not its angle.

    python analyses/arm_extension.py RUN_DIR --n-joints 20 [--seeds 0 1 2] [--grid-size 17] [--out FILE.csv]

RUN_DIR holds ``N<n>_seed<s>/policy.pt`` (e.g. ``results/thesis_her/sac/baseline_her_gamma0``). Prints a line per
seed and their mean; ``--out`` writes the per-seed numbers as CSV (a row per seed; ``r_after_<step>``: the radius
trace). Rule ``arm_extension`` (workflow/rules/analyses.smk) runs it on a config's trained policies.
"""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium
import numpy as np
from far_targets import grid_targets, policy_paths, run_arguments, write_rows
from threadpoolctl import threadpool_limits

from ikrl import ENV_ID
from ikrl.env import OBS_END_EFFECTOR
from ikrl.sac.checkpoint import policy_from_checkpoint

TRACE_STEPS = (5, 20, 50, 100, 200, 400)


def roll_out(policy_path: Path, n_joints: int, grid_size: int, epsilon: float, n_time_steps: int) -> dict:
    targets, far, max_radius = grid_targets(n_joints, grid_size)
    policy = policy_from_checkpoint(policy_path, expected_n_joints=n_joints)
    envs = gymnasium.make_vec(ENV_ID, num_envs=len(targets), vectorization_mode="vector_entry_point",
                              n_joints=n_joints, segment_length=1.0, n_time_steps=n_time_steps, epsilon=epsilon)  # fmt: skip
    try:
        obs, info = envs.reset(options={"target": targets, "angles": np.zeros((len(targets), n_joints))})
        closest = np.asarray(info["distance"], float).copy()
        ee_at_closest = obs[:, OBS_END_EFFECTOR].copy()
        running = np.ones(len(targets), bool)
        radius_after = {}
        ee_last = ee_at_closest.copy()
        for step in range(1, n_time_steps + 1):
            obs, _, terminated, truncated, info = envs.step(policy(obs))
            distance, ee = np.asarray(info["distance"], float), obs[:, OBS_END_EFFECTOR]
            better = running & (distance < closest)
            closest[better], ee_at_closest[better] = distance[better], ee[better]
            # An arm that has ended stays where it ended (the vector env resets it to a random pose on its next step).
            ee_last[running] = ee[running]
            if step in TRACE_STEPS:
                radius_after[step] = np.linalg.norm(ee_last, axis=1) / max_radius
            running &= ~(terminated | truncated)  # solved arms keep their closest point
    finally:
        envs.close()
    target_radius = np.linalg.norm(targets, axis=1)
    ee_radius = np.linalg.norm(ee_at_closest, axis=1)
    off_angle = np.angle(np.exp(1j * (np.arctan2(ee_at_closest[:, 1], ee_at_closest[:, 0])
                                      - np.arctan2(targets[:, 1], targets[:, 0]))))  # fmt: skip
    return {
        "far_targets": int(far.sum()),
        "solved": float(np.mean(closest[far] <= epsilon)),
        "closest": float(closest[far].mean()),
        "target_r": float(np.mean(target_radius[far] / max_radius)),
        "closest_r": float(np.mean(ee_radius[far] / max_radius)),
        "radial_shortfall": float(np.mean(target_radius[far] - ee_radius[far])),
        "off_angle_deg": float(np.degrees(np.abs(off_angle[far])).mean()),
        "r_after": {step: float(r[far].mean()) for step, r in radius_after.items()},
    }


def main(argv: list[str] | None = None) -> int:
    parser = run_arguments(__doc__.splitlines()[0])
    parser.add_argument("--n-time-steps", type=int, default=400)
    args = parser.parse_args(argv)
    paths = policy_paths(parser, args)
    rows = []
    with threadpool_limits(1, user_api="blas"):
        for seed, path in zip(args.seeds, paths, strict=True):
            row = roll_out(path, args.n_joints, args.grid_size, args.epsilon, args.n_time_steps)
            rows.append(row)
            trace = ", ".join(f"{k}: {v:.2f}" for k, v in row["r_after"].items())
            print(f"seed {seed}: {row['far_targets']} far targets (r/R {row['target_r']:.2f}), solved {row['solved']:.2f}, "
                  f"closest {row['closest']:.2f}; at the closest point r/R {row['closest_r']:.2f} (shortfall "
                  f"{row['radial_shortfall']:.2f}), {row['off_angle_deg']:.1f} deg off; r/R after step {trace}")  # fmt: skip
    mean = {
        k: np.mean([r[k] for r in rows])
        for k in ("solved", "closest", "closest_r", "radial_shortfall", "off_angle_deg")
    }
    trace = ", ".join(f"{k}: {np.mean([r['r_after'][k] for r in rows]):.2f}" for k in rows[0]["r_after"])
    print(f"mean of {len(rows)} seeds: solved {mean['solved']:.2f}, closest {mean['closest']:.2f}, at the closest point "
          f"r/R {mean['closest_r']:.2f} (shortfall {mean['radial_shortfall']:.2f}), {mean['off_angle_deg']:.1f} deg off; "
          f"r/R after step {trace}")  # fmt: skip
    # the episode length travels with the numbers, so a table of them states what they were measured with
    flat = [
        {
            **{k: v for k, v in r.items() if k != "r_after"},
            **{f"r_after_{k}": v for k, v in r["r_after"].items()},
            "n_time_steps": args.n_time_steps,
        }
        for r in rows
    ]
    write_rows(flat, args.seeds, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
