"""Training-history files: a row per SAC episode or per latent-model validation, keyed by the run.

The training commands write them (one per seed), Table 5.2 and the training-curve figures read them;
the key columns come first, so concatenated histories of many runs stay tellable apart.
"""

from __future__ import annotations

import io
from collections.abc import Iterable
from pathlib import Path

import numpy as np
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


def read_sac_history(path: str | Path, columns: Iterable[str] = ()) -> pd.DataFrame:
    """One SAC run's history as its trainer wrote it, complete; ValueError naming the file otherwise.

    Complete: every row as long as the header and the last one ended (``ikrl.validation.check_complete_csv``:
    a file cut inside its last row still parses, into a shorter number or empty values), one run's keys, and
    a row per episode: episodes 1, 2, ..., its last episode (a history with rows lost or repeated disagrees
    with its own episode count). ``columns``: those it must have besides the keys and ``episode``."""
    from ikrl.validation import check_complete_csv

    what = f"training history {path}"
    try:
        with open(path, encoding="utf-8", newline="") as handle:
            text = handle.read()
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"cannot read {what}: {error}") from error
    try:
        check_complete_csv(text)
        history = pd.read_csv(io.StringIO(text), dtype={"variant": str})
    except (ValueError, pd.errors.ParserError) as error:
        raise ValueError(f"{what} is unreadable or incomplete: {error}") from error
    if missing := sorted({*SAC_KEYS, "episode", *columns} - set(history.columns)):
        raise ValueError(f"{what} lacks columns {missing}")
    if history.empty:
        raise ValueError(f"{what} has a header and no rows")
    if len(runs := history[list(SAC_KEYS)].drop_duplicates()) > 1:
        raise ValueError(f"{what} mixes runs {runs.to_dict('records')}")
    episodes = pd.to_numeric(history["episode"], errors="coerce").to_numpy()
    if not np.array_equal(episodes, np.arange(1, len(history) + 1)):
        last = history["episode"].iloc[-1]
        raise ValueError(
            f"{what} is incomplete: its {len(history)} rows disagree with its episode count (episodes "
            f"{history['episode'].iloc[0]} to {last}; a row per episode 1 to {last} expected)"
        )
    return history


def read_log_probs(paths: Iterable[str | Path]) -> pd.DataFrame:
    """The SAC histories' keys, episode and log-probability (Table 5.2's input), one row per episode of each;
    each history complete (:func:`read_sac_history`)."""
    columns = [*SAC_KEYS, "episode", "log_prob"]
    return pd.concat([read_sac_history(path, columns)[columns] for path in paths])
