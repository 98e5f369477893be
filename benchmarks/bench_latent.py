"""Latent-model training at thesis size: one seed per run vs a population of seeds, float32 vs bfloat16.

Time per epoch per seed of ``train_latent`` (one seed), of ``train_latent_population`` stacked at S = 1
and S = 10 and of a sequential population (``batching="sequential"``: the seeds one after another in one
process) of S = 10, in float32 and with ``precision="bfloat16"`` (the matmuls under CPU autocast), for the
VAE (latent 4) and the supervised regressor at ``--n-joints``: Table 9.2's settings (10,000 training
samples, batch 2,096, [128, 128] encoder, [256, 256] decoder / regressor), ``--epochs`` epochs after
one warm-up epoch, median of ``--repeats``. Then the quality check of bfloat16: the best validation
loss after ``--quality-epochs`` epochs for seeds 0-2 (one population each precision), mean and
spread, so bfloat16 becomes a default only if it is faster and its loss lies within float32's
seed-to-seed spread.

``--features`` chooses the models' inputs (``raw``: Table 4.1's, as ``config/thesis.yaml``;
``relative``: see docs/latent-models.md): with raw inputs at N >= 10 the models stay at
the zero action's loss, so only ``relative`` shows what bfloat16 costs a model that learns.
``--quality-only`` skips the timing, ``--no-quality`` the quality check. ``--kinds``, ``--train``, ``--val``,
``--test``, ``--batch-size`` and ``--population`` (S of the larger populations) shrink it to a smoke run.

    python benchmarks/bench_latent.py [--n-joints 10] [--epochs 5] [--repeats 3] [--quality-epochs 100]
                                      [--features raw|relative] [--quality-only | --no-quality]

Prints a line per kind (seconds per epoch per seed of every column) and one per quality check; writes the timing
rows and the quality rows with the machine's description as JSON.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch
from machine import machine_info

from ikrl.data import DEFAULT_SIZES, generate_dataset, save_dataset
from ikrl.latent import LatentConfig, train_latent
from ikrl.latent.kinds import LATENT_KINDS, has_latent_dim
from ikrl.latent.population import train_latent_population


def columns(population: int) -> tuple[tuple[str, int | None, str], ...]:
    """(name, seeds of the run (None: train_latent), batching) of each timed column."""
    s = population
    return (("single", None, "stacked"), ("S1", 1, "stacked"), (f"S{s}", s, "stacked"), (f"S{s}seq", s, "sequential"))


def config(kind: str, n_joints: int, epochs: int, precision: str, features: str = "raw", **sizes) -> LatentConfig:
    """Table 9.2's settings (``sizes``: another ``batch_size``)."""
    return LatentConfig.thesis(kind, n_joints, latent_dim=4 if has_latent_dim(kind) else None, num_epochs=epochs,
                               val_interval=10**6, precision=precision, features=features, **sizes)  # fmt: skip


def per_seed_epoch_seconds(kind, n_joints, dataset, epochs, precision, n_seeds, tmp: Path, features="raw",
                           batching="stacked", **sizes) -> float:  # fmt: skip
    """Wall seconds per epoch per seed: (time of 1 + epochs epochs - time of 1 epoch) / epochs / seeds."""

    def run(num_epochs: int) -> float:
        cfg = config(kind, n_joints, num_epochs, precision, features, **sizes)
        start = time.perf_counter()
        if n_seeds is None:
            train_latent(cfg, dataset, tmp / "single", seed=0, progress=False)
        else:
            train_latent_population(cfg, dataset, [tmp / f"pop{s}" for s in range(n_seeds)], seeds=range(n_seeds),
                                    progress=False, batching=batching)  # fmt: skip
        return time.perf_counter() - start

    one = run(1)  # first, so that one-time costs (lazy initialisation, caches) fall on it, not on the difference
    return (run(1 + epochs) - one) / epochs / (1 if n_seeds is None else n_seeds)


def quality_check(kind: str, args, dataset: Path, tmp: Path, quality: list) -> dict:
    """Best validation loss after ``--quality-epochs`` epochs, seeds 0-2, in each precision (appended to quality)."""
    for precision in ("float32", "bfloat16"):
        cfg = config(kind, args.n_joints, args.quality_epochs, precision, args.features, batch_size=args.batch_size)
        cfg = cfg.replace(val_interval=min(5, args.quality_epochs))
        start = time.perf_counter()
        results = train_latent_population(cfg, dataset, [tmp / f"q{s}" for s in range(3)], seeds=[0, 1, 2],
                                          progress=False)  # fmt: skip
        seconds = time.perf_counter() - start
        losses = [r.best_val_loss for r in results]
        quality.append({"kind": kind, "precision": precision, "features": args.features, "epochs": args.quality_epochs,
                        "best_val_loss": losses, "mean": statistics.mean(losses), "std": statistics.stdev(losses),
                        "seconds": seconds})  # fmt: skip
        print(f"{kind:10s} {precision:8s} {args.features}: best val loss after {args.quality_epochs} epochs, seeds 0-2: "
              f"{statistics.mean(losses):.4f} +- {statistics.stdev(losses):.4f} {losses} ({seconds:.0f} s)",
              flush=True)  # fmt: skip
    return {"kind": kind, "n_joints": args.n_joints}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-joints", type=int, default=10)
    parser.add_argument("--epochs", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quality-epochs", type=int, default=100)
    parser.add_argument("--features", choices=("raw", "relative"), default="raw")
    parser.add_argument("--quality-only", action="store_true", help="skip the timing, run the quality check only")
    parser.add_argument("--no-quality", action="store_true", help="the timing only")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/latent.json"))
    parser.add_argument("--kinds", nargs="+", choices=list(LATENT_KINDS), default=list(LATENT_KINDS))
    parser.add_argument("--train", type=int, default=DEFAULT_SIZES["train"], help="training samples (Table 9.2)")
    parser.add_argument("--val", type=int, default=DEFAULT_SIZES["val"], help="validation samples")
    parser.add_argument("--test", type=int, default=DEFAULT_SIZES["test"], help="test samples")
    parser.add_argument("--batch-size", type=int, default=2096, help="Table 9.2")
    parser.add_argument("--population", type=int, default=10, help="seeds of the larger populations (S)")
    args = parser.parse_args(argv)
    if min(args.n_joints, args.epochs, args.repeats, args.quality_epochs, args.train, args.val, args.test,
           args.batch_size, args.population) < 1:  # fmt: skip
        parser.error("--n-joints, --epochs, --repeats, --quality-epochs, --train, --val, --test, --batch-size and "
                     "--population must be >= 1")  # fmt: skip
    timed = columns(args.population)
    sizes = {"batch_size": args.batch_size}
    torch.set_num_threads(1)
    rows, quality = [], []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        dataset = tmp / "dataset.npz"
        data_sizes = {"train": args.train, "val": args.val, "test": args.test}
        save_dataset(dataset, generate_dataset(args.n_joints, target_mode="position", seed=0, sizes=data_sizes))
        for kind in args.kinds:
            if args.quality_only:
                rows.append(quality_check(kind, args, dataset, tmp, quality))
                continue
            for precision in ("float32", "bfloat16"):  # warm-up: the first runs in a process pay one-time costs
                for n_seeds in (None, args.population):
                    per_seed_epoch_seconds(kind, args.n_joints, dataset, 1, precision, n_seeds, tmp, args.features,
                                           **sizes)  # fmt: skip
            row = {"kind": kind, "n_joints": args.n_joints}
            for precision in ("float32", "bfloat16"):
                for name, n_seeds, batching in timed:
                    times = [per_seed_epoch_seconds(kind, args.n_joints, dataset, args.epochs, precision, n_seeds, tmp,
                                                    args.features, batching, **sizes)
                             for _ in range(args.repeats)]  # fmt: skip
                    row[f"{precision}_{name}_s_per_epoch_per_seed"] = statistics.median(times)
                    row[f"{precision}_{name}_repeats"] = times
            base = row["float32_single_s_per_epoch_per_seed"]
            for key in [k for k in row if k.endswith("_s_per_epoch_per_seed")]:
                row[key.replace("_s_per_epoch_per_seed", "_speedup_vs_single_float32")] = base / row[key]
            rows.append(row)
            print(
                f"{kind:10s} N={args.n_joints}: s/epoch/seed "
                + "  ".join(
                    f"{p} {n} {row[f'{p}_{n}_s_per_epoch_per_seed']:.3f}"
                    for p in ("float32", "bfloat16")
                    for n, _, _ in timed
                ),
                flush=True,
            )
            if not args.no_quality:
                quality_check(kind, args, dataset, tmp, quality)
    out = {"machine": machine_info(torch=torch.__version__), "settings": vars(args) | {"out": str(args.out)},
           "timing": rows, "quality": quality}  # fmt: skip
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
