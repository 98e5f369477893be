"""Throughput of the classical IK solvers (CCD, FABRIK, DLS) against the number of joints.

For every solver and N, one batch of targets drawn by eq. 4.4 is solved from the straight
start pose (all angles 0, end effector at (N, 0)) with the default budget (20·N
iterations) and precision (0.1). Reported per cell: the median wall time of the repeats
(time.perf_counter, after one warm-up run), solves per second (batch size / median time),
the mean iterations used and the solved ratio. Results go to a JSON file with the
machine's description, and a table is printed.

    python benchmarks/bench_solvers.py            # B = 1000, 5 repeats
    python benchmarks/bench_solvers.py --quick    # B = 200, 1 repeat (a smoke run)
    python benchmarks/bench_solvers.py --n-joints 2 5 --batch 4 --repeats 1
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from machine import machine_info

from ikrl.solvers import DEFAULT_EPSILON, SOLVERS, default_max_iterations
from ikrl.targets import sample_targets

JOINT_COUNTS = (2, 5, 10, 15, 20)


def bench_cell(name: str, n_joints: int, batch: int, repeats: int, seed: int) -> dict[str, object]:
    targets = sample_targets(np.random.default_rng(seed), batch, n_joints)
    q0 = np.zeros((batch, n_joints))
    solve = SOLVERS[name].solve
    result = solve(targets, q0)  # warm-up; the solvers are deterministic, so it is also the result
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        solve(targets, q0)
        seconds.append(time.perf_counter() - start)
    median = statistics.median(seconds)
    return {
        "solver": name,
        "n_joints": n_joints,
        "batch": batch,
        "max_iterations": default_max_iterations(n_joints),
        "repeats": repeats,
        "median_seconds": median,
        "solves_per_second": batch / median,
        "mean_iterations": float(result.iterations.mean()),
        "solved_ratio": float(result.solved.mean()),
    }


def print_table(cells: list[dict[str, object]]) -> None:
    header = f"{'solver':<8} {'N':>3} {'median s':>10} {'solves/s':>11} {'mean iter':>10} {'solved':>7}"
    print(header)
    print("-" * len(header))
    for cell in cells:
        print(
            f"{cell['solver']:<8} {cell['n_joints']:>3} {cell['median_seconds']:>10.4f} "
            f"{cell['solves_per_second']:>11.0f} {cell['mean_iterations']:>10.2f} {cell['solved_ratio']:>7.3f}"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/solvers.json"))
    parser.add_argument("--quick", action="store_true", help="smoke run: batch 200, 1 repeat")
    parser.add_argument("--batch", type=int, default=None, help="targets per solve (default 1000, quick 200)")
    parser.add_argument("--repeats", type=int, default=None, help="timed runs per cell (default 5, quick 1)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-joints", type=int, nargs="+", default=list(JOINT_COUNTS))
    args = parser.parse_args(argv)
    batch = args.batch or (200 if args.quick else 1000)
    repeats = args.repeats or (1 if args.quick else 5)
    if batch < 1 or repeats < 1 or min(args.n_joints) < 1:
        parser.error("--batch, --repeats and --n-joints must be >= 1")

    cells = [bench_cell(name, n_joints, batch, repeats, args.seed) for name in SOLVERS for n_joints in args.n_joints]
    print_table(cells)
    report = {
        "benchmark": "classical IK solvers, batched, from the straight pose to eq. 4.4 targets",
        "epsilon": DEFAULT_EPSILON,
        "seed": args.seed,
        "quick": args.quick,
        "machine": machine_info(),
        "results": cells,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
