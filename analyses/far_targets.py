"""What the far-target diagnoses share (``arm_extension.py``, ``myopic_gap.py``): their arguments, each seed's
policy file in a run directory, the grid's targets in the outer quarter of the reach, and their CSV output.

The outer quarter: the targets of the K x K polar grid (Table 6.1's) farther than 3/4 of the reach from the base,
where a trained N = 20 policy fails (docs/findings.md, "Why N = 20 stays at half the grid"). The diagnoses model
Table 9.1's arm: unit segments, an action added to the joint angles as it is (``MODELLED_ARM``); a policy trained on
another arm is refused, naming the setting, rather than measured on the wrong one.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from ikrl.evaluate import PolarGrid
from ikrl.io import write_csv
from ikrl.kinematics import reach, segment_lengths
from ikrl.sac.checkpoint import load_checkpoint

OUTER_FRACTION = 0.75
# The environment settings the diagnoses' arithmetic assumes (FK of unit segments, q + a), as a training env records them.
MODELLED_ARM = {"segment_length": 1.0, "action_mode": "strategic", "rescale_actions": False, "discrete_mode": False,
                "task_type": "ReachGoalTask"}  # fmt: skip


def run_arguments(description: str) -> argparse.ArgumentParser:
    """RUN_DIR (``results/<config>/sac/<variant>``), --n-joints, --seeds, --grid-size, --epsilon, --out."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("run_dir", type=Path, help="results/<config>/sac/<variant>")
    parser.add_argument("--n-joints", type=int, required=True)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--grid-size", type=int, default=17)
    parser.add_argument("--epsilon", type=float, default=0.1, help="success radius (Table 9.1)")
    parser.add_argument("--out", type=Path, help="also write the per-seed numbers as CSV (a row per seed)")
    return parser


def policy_paths(parser: argparse.ArgumentParser, args: argparse.Namespace) -> list[Path]:
    """Each seed's ``N<n>_seed<s>/policy.pt`` under RUN_DIR; a missing one ends the script naming it (exit 2)."""
    paths = [args.run_dir / f"N{args.n_joints}_seed{seed}" / "policy.pt" for seed in args.seeds]
    for path in paths:
        if not path.is_file():
            parser.error(f"no policy at {path} (RUN_DIR holds N<n>_seed<s>/policy.pt of each --seeds)")
        env_kwargs = load_checkpoint(path, expected_n_joints=args.n_joints).metadata.get("env_kwargs") or {}
        other = {key: env_kwargs[key] for key, modelled in MODELLED_ARM.items()
                 if key in env_kwargs and not np.all(np.asarray(env_kwargs[key]) == modelled)}  # fmt: skip
        if other:
            parser.error(f"{path} was trained on an arm with {other}; these diagnoses model {MODELLED_ARM}")
    if args.grid_size < 2:
        parser.error(f"--grid-size must be >= 2 (a grid with an outer quarter), got {args.grid_size}")
    return paths


def grid_targets(n_joints: int, grid_size: int) -> tuple[np.ndarray, np.ndarray, float]:
    """The grid's targets (K^2, 2) of a unit-segment arm, the mask of its outer quarter, and the reach."""
    max_radius = reach(segment_lengths(n_joints, 1.0))
    targets = PolarGrid.cell_centres(max_radius, grid_size).targets
    return targets, np.linalg.norm(targets, axis=1) / max_radius > OUTER_FRACTION, max_radius


def write_rows(rows: list[dict], seeds: list[int], out: Path | None) -> None:
    """The per-seed numbers as a CSV with a ``seed`` column first (atomically), where ``--out`` asks for it."""
    if out is not None:
        write_csv(pd.DataFrame([{"seed": seed, **row} for seed, row in zip(seeds, rows, strict=True)]), out)
