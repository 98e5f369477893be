"""Latent action models: the conditional VAE and the supervised regressor (thesis Ch. 4.4-4.5, Table 5.1).

* :mod:`ikrl.latent.kinds`: :data:`LATENT_KINDS`, one record per model kind (its model class, objective
  outputs, SAC actor, numpy form, whether it has a latent dimension).
* :mod:`ikrl.latent.models`: :class:`CVAE` (``encode``, ``decode(z, ee, q, postprocess)``),
  :class:`Regressor` (``predict(target, ee, q, postprocess)``), :class:`PostProcessor`.
* :mod:`ikrl.latent.losses`: imitation, distance, IK loss, KL.
* :mod:`ikrl.latent.config`: :class:`LatentConfig` (Table 9.2) and its checks.
* :mod:`ikrl.latent.objective`: the training objective (``objective.objective``), :func:`evaluate_model`,
  :class:`NonFiniteLossError`. (The function is not exported here: ``ikrl.latent.objective`` is the module.)
* :mod:`ikrl.latent.checkpoint`: :func:`save_checkpoint`, :func:`load_checkpoint`, :func:`load_latent_model`.
* :mod:`ikrl.latent.train`: :func:`train_latent` (one seed), its history and result.
* :mod:`ikrl.latent.population`: every seed of a group as one vmapped computation.
* :mod:`ikrl.latent.resume`: resume states of :func:`train_latent`.
* :mod:`ikrl.latent.select`: :func:`select_best` (Table 5.1, from checkpoint metadata).

The names below are imported on first use (PEP 562), so that ``ikrl.latent.kinds`` is read without torch
(the CLI builds its choices from it).
"""

import importlib
from typing import Any

_EXPORTS = {
    "CVAE": "ikrl.latent.models",
    "LATENT_KINDS": "ikrl.latent.kinds",
    "LatentConfig": "ikrl.latent.config",
    "LatentKind": "ikrl.latent.kinds",
    "LatentTrainingResult": "ikrl.latent.train",
    "NonFiniteLossError": "ikrl.latent.objective",
    "PostProcessor": "ikrl.latent.models",
    "Regressor": "ikrl.latent.models",
    "VAEOutput": "ikrl.latent.models",
    "build_model": "ikrl.latent.models",
    "checkpoint_summary": "ikrl.latent.select",
    "distance_loss": "ikrl.latent.losses",
    "evaluate_model": "ikrl.latent.objective",
    "history_columns": "ikrl.latent.train",
    "ik_loss": "ikrl.latent.losses",
    "imitation_loss": "ikrl.latent.losses",
    "kl_divergence": "ikrl.latent.losses",
    "latent_kind": "ikrl.latent.kinds",
    "load_checkpoint": "ikrl.latent.checkpoint",
    "load_latent_model": "ikrl.latent.checkpoint",
    "save_checkpoint": "ikrl.latent.checkpoint",
    "select_best": "ikrl.latent.select",
    "train_latent": "ikrl.latent.train",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})
