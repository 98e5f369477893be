"""What the far-target diagnoses share (``arm_extension.py``, ``myopic_gap.py``): their arguments, each seed's
policy file in a run directory, and the grid's targets in the outer quarter of the reach.

The outer quarter: the targets of the K x K polar grid (Table 6.1's) farther than 3/4 of the reach from the base,
where a trained N = 20 policy fails (docs/findings.md, "Why N = 20 stays at half the grid").
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ikrl.evaluate import PolarGrid
from ikrl.kinematics import reach, segment_lengths

OUTER_FRACTION = 0.75


def run_arguments(description: str) -> argparse.ArgumentParser:
    """RUN_DIR (``results/<config>/sac/<variant>``), --n-joints, --seeds, --grid-size, --epsilon."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("run_dir", type=Path, help="results/<config>/sac/<variant>")
    parser.add_argument("--n-joints", type=int, required=True)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--grid-size", type=int, default=17)
    parser.add_argument("--epsilon", type=float, default=0.1, help="success radius (Table 9.1)")
    return parser


def policy_path(run_dir: Path, n_joints: int, seed: int) -> Path:
    return run_dir / f"N{n_joints}_seed{seed}" / "policy.pt"


def grid_targets(n_joints: int, grid_size: int) -> tuple[np.ndarray, np.ndarray, float]:
    """The grid's targets (K^2, 2) of a unit-segment arm, the mask of its outer quarter, and the reach."""
    max_radius = reach(segment_lengths(n_joints, 1.0))
    targets = PolarGrid.cell_centres(max_radius, grid_size).targets
    return targets, np.linalg.norm(targets, axis=1) / max_radius > OUTER_FRACTION, max_radius
