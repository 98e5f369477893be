"""Checkpoints of latent models: writing them, reading them back, rebuilding the model of one.

A checkpoint is ``{"format_version": 1, "state_dict": {name: tensor}, "metadata": {...}}`` with
plain Python values only, so ``torch.load(path, weights_only=True)`` reads it (and refuses pickled
code). Metadata (:func:`checkpoint_metadata` and the per-file keys ``train_latent`` adds):
``kind`` (a name of ``ikrl.latent.kinds.LATENT_KINDS``: "vae" | "supervised"), ``n_joints``,
``latent_dim`` (None for a kind without one), ``loss`` ("distance" | "imitation"), ``seed``, ``role``
("best" | "last"), ``epoch``, ``val_loss``, ``val_distance``, ``test_loss``, ``test_distance``, ``model``
(constructor arguments), ``config`` (:meth:`LatentConfig.to_dict`), ``dataset`` (the dataset's metadata),
``dataset_path``, ``ikrl_version``, ``torch_version``.

Table 5.1's selection (``ikrl.latent.select``) and the SAC actors that freeze a latent model
(``ikrl.sac.latent_actors``) read checkpoints through :func:`load_checkpoint` /
:func:`load_latent_model`, which name the file in every refusal.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from ikrl.io import atomic_output, first_non_finite, load_weights_only
from ikrl.latent.config import LatentConfig
from ikrl.latent.models import LatentModel, build_model

CHECKPOINT_FORMAT_VERSION = 1


def checkpoint_metadata(
    config: LatentConfig,
    seed: int,
    model: LatentModel,
    dataset_metadata: Mapping[str, Any],
    dataset_path: str | os.PathLike,
) -> dict[str, Any]:
    """The metadata both checkpoints of a run share (the per-file keys: role, epoch, losses)."""
    from ikrl import __version__

    return {
        "kind": config.kind,
        "n_joints": config.n_joints,
        "latent_dim": config.latent_dim,
        "loss": config.loss,
        "seed": seed,
        "model": dict(model.hparams),
        "config": config.to_dict(),
        "dataset": dataset_metadata,
        "dataset_path": str(dataset_path),
        "ikrl_version": __version__,
        "torch_version": str(torch.__version__),
    }


def save_checkpoint(path: str | os.PathLike, model: LatentModel, metadata: Mapping[str, Any]) -> Path:
    """Write ``{"format_version", "state_dict", "metadata"}`` to ``path`` atomically."""
    state = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    payload = {"format_version": CHECKPOINT_FORMAT_VERSION, "state_dict": state, "metadata": dict(metadata)}
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as handle:
            torch.save(payload, handle)
    return Path(path)


REQUIRED_METADATA = ("kind", "n_joints", "latent_dim", "loss", "seed", "epoch", "val_loss", "model")


def load_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    """The checkpoint's payload (``weights_only=True``); ValueError naming the file if it is unusable."""
    path = Path(path)
    payload = load_weights_only(path, "latent checkpoint")  # names the file: corrupt, truncated, pickled code
    if not isinstance(payload, dict) or not isinstance(payload.get("metadata"), dict):
        raise ValueError(f"{path}: not an ikrl latent checkpoint (no metadata)")
    if payload.get("format_version") != CHECKPOINT_FORMAT_VERSION:
        raise ValueError(
            f"{path}: checkpoint format_version is {payload.get('format_version')!r}, "
            f"this ikrl reads {CHECKPOINT_FORMAT_VERSION}"
        )
    missing = [k for k in REQUIRED_METADATA if k not in payload["metadata"]]
    if missing:
        raise ValueError(f"{path}: checkpoint metadata lacks {missing}")
    if (bad := first_non_finite(payload.get("state_dict"), "state_dict")) is not None:
        raise ValueError(f"{path}: checkpoint holds non-finite weights: {bad}; did its training diverge?")
    return payload


def load_latent_model(
    path: str | os.PathLike,
    expect_kind: str | None = None,
    expect_n_joints: int | None = None,
    expect_latent_dim: int | None = None,
) -> tuple[LatentModel, dict[str, Any]]:
    """Rebuild the model of a checkpoint, in eval mode, and return it with its metadata.

    Each ``expect_*`` that is not None must equal the checkpoint's value, else ValueError
    naming the file, the key and both values.
    """
    payload = load_checkpoint(path)
    metadata = payload["metadata"]
    for key, wanted in (("kind", expect_kind), ("n_joints", expect_n_joints), ("latent_dim", expect_latent_dim)):
        if wanted is not None and metadata[key] != wanted:
            raise ValueError(f"{path}: checkpoint has {key}={metadata[key]!r}, expected {key}={wanted!r}")
    try:
        model = build_model(metadata["kind"], dict(metadata["model"]))
        model.load_state_dict(payload["state_dict"])
    except (TypeError, ValueError, RuntimeError, KeyError) as exc:
        raise ValueError(f"{path}: checkpoint weights do not fit its model metadata ({exc})") from exc
    model.eval()
    return model, metadata
