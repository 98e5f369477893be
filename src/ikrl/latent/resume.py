"""Resume states of a latent-model run (see ``ikrl.resume``), written between two epochs.

The state: the model's weights, Adam's state, the torch generator (reparameterisation noise and
shuffling), the number of epochs done, the validation history so far and the best-so-far
weights with their epoch and validation loss. The model is initialised and everything random is
drawn from that one generator, so a resumed run ends with the same ``best.pt``, ``last.pt`` and
history as an uninterrupted one, bit for bit.

A state is used only by its own run: same ``LatentConfig``, seed and dataset (by its metadata);
otherwise loading refuses, naming the file and what differs.

A population's state (``ikrl.latent.population``, format :data:`POPULATION_FORMAT`) holds the same
per seed, with the seeds' weights stacked and one Adam over them: :func:`save_population`,
:func:`load_population`. The training loops pass their state in explicitly (they are functions,
not objects); the file format is this module's.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch

from ikrl import resume as common

FORMAT = "ikrl.latent.resume"
POPULATION_FORMAT = "ikrl.latent.population.resume"
FORMAT_VERSION = 1
"""Bump it when a state's contents change, so an older file is refused, not misread."""


def check_batching(path: str | os.PathLike, batching: str) -> None:
    """Refuse, naming the setting, a resume state that the other ``latent.batching`` wrote: a stacked
    population's state where a sequential job looks for its first seed's, or the other way round."""
    path = Path(path)
    if not path.exists():
        return
    writers: dict[Any, str] = {POPULATION_FORMAT: "stacked", FORMAT: "sequential"}
    wrote = writers.get(common.load_state_any(path).get("format"))
    if wrote is not None and wrote != batching:
        raise ValueError(
            f"{path} is the resume state of a {wrote} latent job (latent.batching: {wrote}), this job trains "
            f"{batching}: rerun with latent.batching: {wrote} to resume it, or delete it to start over"
        )


def identity(config_dict: Mapping[str, Any], seed: int, dataset_metadata: Mapping[str, Any]) -> dict[str, Any]:
    """What must match for a resume state to belong to this run."""
    return {"config": dict(config_dict), "seed": int(seed), "dataset": dict(dataset_metadata)}


def _clone(state: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in state.items()}


def save(
    path: str | os.PathLike,
    run_identity: Mapping[str, Any],
    *,
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    generator: torch.Generator,
    epochs_done: int,
    history: list[dict[str, float]],
    best_val: float,
    best_epoch: int,
    best_state: Mapping[str, torch.Tensor] | None,
) -> Path:
    return common.save_state(
        path,
        {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "identity": dict(run_identity),
            "model": _clone(model.state_dict()),
            "optimizer": optimizer.state_dict(),
            "generator": generator.get_state(),
            "epochs_done": int(epochs_done),
            "history": [dict(row) for row in history],
            "best": {
                "val_loss": float(best_val),
                "epoch": int(best_epoch),
                "state": None if best_state is None else _clone(best_state),
            },
        },
    )


def load(
    path: str | os.PathLike,
    run_identity: Mapping[str, Any],
    *,
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    generator: torch.Generator,
) -> tuple[common.ResumeInfo, dict[str, Any]]:
    """Restore model, optimiser and generator in place; return the info and the loop's state.

    The loop's state: ``epochs_done``, ``history`` (list of rows), ``best_val``, ``best_epoch``,
    ``best_state``.
    """
    path = Path(path)
    data = common.load_state(path, FORMAT, FORMAT_VERSION)
    common.check_identity(path, data.get("identity", {}), run_identity)
    try:
        model.load_state_dict(data["model"])
        optimizer.load_state_dict(data["optimizer"])
        generator.set_state(data["generator"])
        best = data["best"]
        loop = {
            "epochs_done": int(data["epochs_done"]),
            "history": [dict(row) for row in data["history"]],
            "best_val": float(best["val_loss"]),
            "best_epoch": int(best["epoch"]),
            "best_state": best["state"],
        }
    except (KeyError, TypeError, ValueError, RuntimeError) as error:
        raise ValueError(f"resume state {path} does not restore this run: {type(error).__name__}: {error}") from error
    return common.ResumeInfo(path, "epoch", loop["epochs_done"], common.read_progress(path)), loop


# ------------------------------------------------------------------ populations (ikrl.latent.population)


def population_identity(
    config_dict: Mapping[str, Any], seeds: list[int], dataset_metadata: Mapping[str, Any]
) -> dict[str, Any]:
    """What must match for a population's resume state to belong to this population."""
    return {"config": dict(config_dict), "seeds": list(seeds), "dataset": dict(dataset_metadata)}


def save_population(
    path: str | os.PathLike,
    run_identity: Mapping[str, Any],
    params: Mapping[str, torch.Tensor],
    optimizer: torch.optim.Optimizer,
    generators: list[torch.Generator],
    epochs_done: int,
    histories: list[list[dict[str, float]]],
    best_val: list[float],
    best_epoch: list[int],
    best_state: Sequence[Mapping[str, torch.Tensor] | None],
) -> Path:
    """A population's state: the stacked weights, the one Adam over them, each seed's generator,
    history and best-so-far weights."""
    return common.save_state(
        path,
        {
            "format": POPULATION_FORMAT,
            "format_version": FORMAT_VERSION,
            "identity": dict(run_identity),
            "params": {k: v.detach().clone() for k, v in params.items()},
            "optimizer": optimizer.state_dict(),
            "generators": [g.get_state() for g in generators],
            "epochs_done": int(epochs_done),
            "histories": [[dict(row) for row in history] for history in histories],
            "best": [
                {"val_loss": float(v), "epoch": int(e), "state": s} for v, e, s in zip(best_val, best_epoch, best_state)
            ],
        },
    )


def load_population(
    path: str | os.PathLike,
    run_identity: Mapping[str, Any],
    params: Mapping[str, torch.Tensor],
    optimizer: torch.optim.Optimizer,
    generators: list[torch.Generator],
):
    """Restore the stacked weights, Adam and the generators in place; return ``(epochs_done, histories,
    best_val, best_epoch, best_state, info)``, each per-seed entry a list in seed order."""
    path = Path(path)
    data = common.load_state(path, POPULATION_FORMAT, FORMAT_VERSION)
    common.check_identity(path, data.get("identity", {}), run_identity)
    try:
        with torch.no_grad():
            for k, v in params.items():
                if data["params"][k].shape != v.shape:
                    raise ValueError(
                        f"parameter {k} of shape {tuple(data['params'][k].shape)}, expected {tuple(v.shape)}"
                    )
                v.copy_(data["params"][k])
        optimizer.load_state_dict(data["optimizer"])
        for generator, state in zip(generators, data["generators"], strict=True):
            generator.set_state(state)
        best = data["best"]
        out = (
            int(data["epochs_done"]),
            [[dict(row) for row in history] for history in data["histories"]],
            [float(b["val_loss"]) for b in best],
            [int(b["epoch"]) for b in best],
            [b["state"] for b in best],
        )
    except (KeyError, TypeError, ValueError, RuntimeError) as error:
        raise ValueError(f"resume state {path} does not restore this run: {type(error).__name__}: {error}") from error
    return (*out, common.ResumeInfo(path, "epoch", out[0], common.read_progress(path)))
