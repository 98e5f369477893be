"""Training-history files: a row per SAC episode or per latent-model validation, keyed by the run.

The training commands write them (one per seed), Table 5.2 and the training-curve figures read them;
the key columns come first, so concatenated histories of many runs stay tellable apart.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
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


def _read_complete(path: str | os.PathLike, keys: tuple[str, ...], index: str, columns: Iterable[str]) -> pd.DataFrame:
    """A history file as its trainer wrote it: every row as long as the header and the last one ended
    (``ikrl.validation.check_complete_csv``: a file cut inside its last row still parses, into a shorter number
    or empty values), the run's ``keys``, ``index`` and ``columns`` present, rows, one run. ValueError naming the
    file otherwise."""
    from ikrl.validation import read_complete_csv

    what = f"training history {path}"
    try:
        history = read_complete_csv(path, dtype={key: str for key in ("variant", "kind", "loss") if key in keys})
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"cannot read {what}: {error}") from error
    except (ValueError, pd.errors.ParserError) as error:
        raise ValueError(f"{what} is unreadable or incomplete: {error}") from error
    if missing := sorted({*keys, index, *columns} - set(history.columns)):
        raise ValueError(f"{what} lacks columns {missing}")
    if history.empty:
        raise ValueError(f"{what} has a header and no rows")
    if len(runs := history[list(keys)].drop_duplicates()) > 1:
        raise ValueError(f"{what} mixes runs {runs.to_dict('records')}")
    return history


def read_sac_history(path: str | os.PathLike, columns: Iterable[str] = ()) -> pd.DataFrame:
    """One SAC run's history as its trainer wrote it, complete; ValueError naming the file otherwise.

    Complete: every row as long as the header and the last one ended (a cut inside the last row is refused,
    not read as a shorter number), one run's keys, and a row per episode: episodes 1, 2, ..., its last
    episode (a history with rows lost or repeated disagrees with its own episode count). ``columns``: those
    it must have besides the keys and ``episode``. Everything that reads a SAC ``history.csv`` reads it here
    (Table 5.2, the training figures, the results archive)."""
    history = _read_complete(path, SAC_KEYS, "episode", columns)
    episodes = pd.to_numeric(history["episode"], errors="coerce").to_numpy()
    if not np.array_equal(episodes, np.arange(1, len(history) + 1)):
        last = history["episode"].iloc[-1]
        raise ValueError(
            f"training history {path} is incomplete: its {len(history)} rows disagree with its episode count "
            f"(episodes {history['episode'].iloc[0]} to {last}; a row per episode 1 to {last} expected)"
        )
    return history


def read_latent_history(path: str | Path, columns: Iterable[str] = ()) -> pd.DataFrame:
    """One latent model's validation history as its trainer wrote it, complete; ValueError naming the file.

    Complete as :func:`read_sac_history` checks it (rows as long as the header, the last one ended, one
    run's keys), and validations at the epochs the trainer validates at (``ikrl.latent.train``): epoch 0,
    then every ``val_interval`` epochs, and the last epoch, so epochs rise from 0 in equal steps, the last
    step no longer than the others. A row lost or repeated where that spacing shows it is refused; a lost
    last row (which leaves equal steps) cannot be told from a shorter run. ``columns``: those it must have
    besides the keys and ``epoch``."""
    history = _read_complete(path, LATENT_KEYS, "epoch", columns)
    epochs = pd.to_numeric(history["epoch"], errors="coerce").to_numpy(dtype=float)
    steps = np.diff(epochs)
    regular = (
        np.isfinite(epochs).all()
        and epochs[0] == 0
        and (steps > 0).all()
        and (len(steps) < 2 or ((steps[:-1] == steps[0]).all() and steps[-1] <= steps[0]))
    )
    if not regular:
        shown = ", ".join(f"{e:g}" for e in epochs[:8]) + (", ..." if len(epochs) > 8 else "")
        raise ValueError(
            f"training history {path} is incomplete: its epochs {shown} are not the trainer's validation "
            f"epochs (0, then every val_interval epochs, then the last): a row lost or repeated"
        )
    return history


def check_distinct_runs(histories: Sequence[pd.DataFrame], paths: Sequence[str | Path], keys: tuple[str, ...]) -> None:
    """Refuse two histories of one run (a file given twice, or a copy): a mean over seeds would count it twice.
    ValueError naming both files and the run."""
    seen: dict[tuple, str | Path] = {}
    for history, path in zip(histories, paths):
        run = tuple(history[key].iloc[0] for key in keys)
        if run in seen:
            named = ", ".join(f"{key} {value}" for key, value in zip(keys, run))
            raise ValueError(
                f"training histories {seen[run]} and {path} are of the same run ({named}); each run counts once"
            )
        seen[run] = path


def read_log_probs(paths: Iterable[str | Path]) -> pd.DataFrame:
    """The SAC histories' keys, episode and log-probability (Table 5.2's input), one row per episode of each;
    each history complete (:func:`read_sac_history`), each of another run."""
    columns = [*SAC_KEYS, "episode", "log_prob"]
    paths = list(paths)
    histories = [read_sac_history(path, columns)[columns] for path in paths]
    check_distinct_runs(histories, paths, SAC_KEYS)
    return pd.concat(histories)
