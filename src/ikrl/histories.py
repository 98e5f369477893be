"""Training-history files: a row per SAC episode or per latent-model validation, keyed by the run.

The training commands write them (one per seed), Table 5.2 and the training-curve figures read them;
the key columns come first, so concatenated histories of many runs stay tellable apart.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import pandas as pd

SAC_KEYS = ("variant", "n_joints", "seed")
LATENT_KEYS = ("kind", "n_joints", "loss", "latent_dim", "seed")


def _keyed(history: pd.DataFrame, keys: dict[str, object]) -> pd.DataFrame:
    """``history`` with one constant column per key, in the keys' order, before its own columns."""
    frame = history.copy()
    for position, (column, value) in enumerate(keys.items()):
        frame.insert(position, column, value)
    return frame


def sac_history(history: pd.DataFrame, variant: str, n_joints: int, seed: int) -> pd.DataFrame:
    """One SAC run's per-episode history (``ikrl.sac``), keyed by variant, N and seed."""
    return _keyed(history, {"variant": variant, "n_joints": n_joints, "seed": seed})


def latent_history(
    history: pd.DataFrame, kind: str, n_joints: int, loss: str, latent_dim: int, seed: int
) -> pd.DataFrame:
    """One latent model's validation history (``ikrl.latent``), keyed by kind, N, loss, latent dim and seed."""
    return _keyed(history, {"kind": kind, "n_joints": n_joints, "loss": loss, "latent_dim": latent_dim, "seed": seed})


def read_log_probs(paths: Iterable[str | Path]) -> pd.DataFrame:
    """The SAC histories' keys, episode and log-probability (Table 5.2's input), one row per episode of each."""
    from ikrl.io import read_table

    columns = [*SAC_KEYS, "episode", "log_prob"]
    return pd.concat([read_table(path, columns, what="training history")[columns] for path in paths])
