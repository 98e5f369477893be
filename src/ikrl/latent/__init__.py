"""Latent action models: the conditional VAE and the supervised regressor (thesis Ch. 4.4-4.5, Table 5.1).

* :mod:`ikrl.latent.models`: :class:`CVAE` (``encode``, ``decode(z, ee, q, postprocess)``),
  :class:`Regressor` (``predict(target, ee, q, postprocess)``), :class:`PostProcessor`.
* :mod:`ikrl.latent.losses`: imitation, distance, IK loss, KL.
* :mod:`ikrl.latent.train`: :class:`LatentConfig`, :func:`train_latent`, checkpoints,
  :func:`load_latent_model`.
* :mod:`ikrl.latent.select`: :func:`select_best` (Table 5.1, from checkpoint metadata).
"""

from ikrl.latent.losses import distance_loss, ik_loss, imitation_loss, kl_divergence
from ikrl.latent.models import CVAE, PostProcessor, Regressor, VAEOutput, build_model
from ikrl.latent.select import checkpoint_summary, select_best
from ikrl.latent.train import (
    LatentConfig,
    LatentTrainingResult,
    NonFiniteLossError,
    evaluate_model,
    history_columns,
    load_checkpoint,
    load_latent_model,
    objective,
    save_checkpoint,
    train_latent,
)

__all__ = [
    "CVAE",
    "LatentConfig",
    "LatentTrainingResult",
    "NonFiniteLossError",
    "PostProcessor",
    "Regressor",
    "VAEOutput",
    "build_model",
    "checkpoint_summary",
    "distance_loss",
    "evaluate_model",
    "history_columns",
    "ik_loss",
    "imitation_loss",
    "kl_divergence",
    "load_checkpoint",
    "load_latent_model",
    "objective",
    "save_checkpoint",
    "select_best",
    "train_latent",
]
