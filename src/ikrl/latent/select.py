"""Best checkpoint per (kind, N, latent dim, loss) across seeds (thesis Table 5.1, docs/thesis.md §8.9).

The thesis found its "best" model with a file-name glob that could match the wrong latent
size (``*latent_4*`` also matches ``latent_40``). Here every fact comes from the checkpoint's
own metadata (written by :func:`ikrl.latent.train.train_latent`); file names play no part.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from pathlib import Path

from ikrl.latent.checkpoint import load_checkpoint

COLUMNS = ["kind", "n_joints", "latent_dim", "loss", "features", "seed", "epoch", "val_loss", "test_loss", "checkpoint"]
GROUP = ("kind", "n_joints", "latent_dim", "loss")


def checkpoint_summary(path: str | os.PathLike) -> dict:
    """One row of :data:`COLUMNS` from a checkpoint's metadata (ValueError naming a bad file)."""
    metadata = load_checkpoint(path)["metadata"]
    row = {k: metadata.get(k) for k in COLUMNS if k not in ("features", "checkpoint")}
    row["features"] = metadata.get("model", {}).get("features", "raw")  # what the model sees (raw before it existed)
    row["latent_dim"] = row["latent_dim"] or None  # supervised: None (0 in older metadata)
    row["checkpoint"] = str(path)
    row["role"] = metadata.get("role")
    val_loss = row["val_loss"]
    if not isinstance(val_loss, (int, float)) or not math.isfinite(val_loss):
        raise ValueError(f"{path}: checkpoint val_loss is {val_loss!r}, not a finite number")
    return row


def best_of(summaries: Iterable[dict]) -> list[dict]:
    """Per group (:data:`GROUP`), the :func:`checkpoint_summary` row with the lowest validation loss; ties go to a
    "best" over a "last" checkpoint, then to the lower seed, then to the path."""
    best: dict[tuple, tuple] = {}
    for row in summaries:
        key = tuple(row[k] for k in GROUP)
        rank = (row["val_loss"], row["role"] != "best", row["seed"], row["checkpoint"])
        if key not in best or rank < best[key][0]:
            best[key] = (rank, row)
    return [row for _, row in best.values()]


def select_best(checkpoint_paths: Iterable[str | os.PathLike]):
    """Per (kind, n_joints, latent_dim, loss), the checkpoint with the lowest validation loss.

    Returns a pandas DataFrame with :data:`COLUMNS`, one row per group, sorted by the group
    keys (``latent_dim`` is a nullable integer column, empty for supervised models). Ties go
    to a "best" over a "last" checkpoint, then to the lower seed, then to the path.
    Passing the same file twice is harmless.
    """
    import pandas as pd

    paths = sorted({str(Path(p)) for p in checkpoint_paths})
    if not paths:
        raise ValueError("select_best needs at least one checkpoint")
    best = best_of([checkpoint_summary(path) for path in paths])
    rows = sorted(best, key=lambda r: (r["kind"], r["n_joints"], r["latent_dim"] or 0, r["loss"]))
    frame = pd.DataFrame([{k: r[k] for k in COLUMNS} for r in rows], columns=COLUMNS)
    frame["latent_dim"] = pd.array([r["latent_dim"] for r in rows], dtype="Int64")
    frame["test_loss"] = pd.to_numeric(frame["test_loss"], errors="raise").astype(float)
    return frame
