"""Latent action models: the conditional VAE and the supervised regressor (thesis Ch. 4.4-4.5, Table 5.1).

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
"""

from ikrl.latent.checkpoint import load_checkpoint, load_latent_model, save_checkpoint
from ikrl.latent.config import LatentConfig
from ikrl.latent.losses import distance_loss, ik_loss, imitation_loss, kl_divergence
from ikrl.latent.models import CVAE, PostProcessor, Regressor, VAEOutput, build_model
from ikrl.latent.objective import NonFiniteLossError, evaluate_model
from ikrl.latent.select import checkpoint_summary, select_best
from ikrl.latent.train import LatentTrainingResult, history_columns, train_latent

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
    "save_checkpoint",
    "select_best",
    "train_latent",
]
