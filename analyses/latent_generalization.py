"""Does a latent model generalise? Train and validation distance of one latent-model run, over its epochs.

The validation distance of the zero action is ~0.16 (the targets lie |N(0, 0.2)| around the end
effector): a model at or above it has learnt nothing that carries over to unseen states. Runs one
``ikrl.latent.train_latent`` at the thesis's hyperparameters (Table 9.2, ``LatentConfig`` defaults)
except what the options change, on a TargetGaussian POSITION dataset made here, and prints the history.

    python analyses/latent_generalization.py --kind vae --n-joints 10 --latent-dim 4 --epochs 600
    python analyses/latent_generalization.py --kind supervised --n-joints 10 --epochs 600
    python analyses/latent_generalization.py --kind vae --n-joints 10 --features relative

Prints the history (epoch, train and validation distance, the VAE's validation KL) and a last line with the best
epoch's and the last epoch's distances and the seconds it took (docs/latent-models.md quotes these).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import torch

from ikrl.data import generate_dataset, save_dataset
from ikrl.latent.config import LatentConfig
from ikrl.latent.kinds import LATENT_KINDS, has_latent_dim
from ikrl.latent.models import FEATURES
from ikrl.latent.train import train_latent


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--kind", choices=list(LATENT_KINDS), default="vae")
    parser.add_argument("--n-joints", type=int, default=10)
    parser.add_argument("--latent-dim", type=int, default=4)
    parser.add_argument("--epochs", type=int, default=600)
    parser.add_argument("--batch-size", type=int, default=2096)
    parser.add_argument("--train", type=int, default=10_000, help="training samples (thesis: 10,000)")
    parser.add_argument("--val", type=int, default=1_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--features", choices=FEATURES, default="raw", help="what the networks see (raw = Table 4.1)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)

    config = LatentConfig.thesis(
        args.kind, args.n_joints, args.latent_dim if has_latent_dim(args.kind) else None,
        num_epochs=args.epochs, batch_size=args.batch_size, val_interval=max(1, args.epochs // 20),
        features=args.features,
    )  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        dataset = Path(tmp) / "dataset.npz"
        sizes = {"train": args.train, "val": args.val, "test": args.val}
        save_dataset(dataset, generate_dataset(args.n_joints, seed=args.seed, target_mode="position", sizes=sizes))
        start = time.perf_counter()
        result = train_latent(config, dataset, Path(tmp) / "run", seed=args.seed, progress=False)
        seconds = time.perf_counter() - start
    history = result.history
    columns = ["epoch", "train_distance", "val_distance"] + (["val_kl"] if has_latent_dim(args.kind) else [])
    print(history[columns].to_string(index=False))
    best = history.loc[history["epoch"] == result.best_epoch].iloc[0]
    last = history.iloc[-1]
    print(
        f"{args.kind} N={args.n_joints}{f' z={args.latent_dim}' if has_latent_dim(args.kind) else ''} {args.features}"
        f" batch={args.batch_size}"
        f" train={args.train}: best epoch {result.best_epoch} (train {best['train_distance']:.3f},"
        f" val {best['val_distance']:.3f}); last epoch {int(last['epoch'])} (train {last['train_distance']:.3f},"
        f" val {last['val_distance']:.3f}); {seconds:.0f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
