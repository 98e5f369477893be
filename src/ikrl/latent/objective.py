"""The training objective of the latent models (thesis Sec. 4.5) on tensors of a dataset split.

* :class:`SplitTensors`: one split of an ``ikrl.data.IKDataset`` as float32 tensors (target, ee, q
  and the action label, None without labels); :func:`split_tensors` makes it.
* :func:`objective` (a model on a batch) and :func:`objective_terms` (a model's output on a batch):
  VAE ``w_rec * L_IK + w_kl * KL`` with ``z`` sampled (reparameterised) in training mode and
  ``z = mu`` in eval mode; supervised ``w_rec * L_IK``. ``L_IK = w_dist * L_dist (+ w_imi * L_imi)``,
  the imitation term only for ``loss="imitation"``; with labels present its value is reported
  either way. The terms: those of :data:`TERMS` the model has.
* :func:`evaluate_model`: the terms on a whole split in eval mode.
* :func:`check_finite`: :class:`NonFiniteLossError` naming the first NaN / infinite term.
* :func:`autocast`: the matmuls in bfloat16 where ``LatentConfig.precision`` says so; the
  objective itself is always computed in float32.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import torch

from ikrl.data import IKDataset
from ikrl.latent.config import LatentConfig
from ikrl.latent.kinds import latent_kind
from ikrl.latent.losses import ik_loss, kl_divergence
from ikrl.latent.models import LatentModel

TERMS = ("loss", "reconstruction", "distance", "imitation", "kl", "log_sigma")
"""Reported quantities, in the order of the history's columns."""


class NonFiniteLossError(ValueError):
    """A loss term became NaN or infinite; the run cannot go on."""

    def __init__(self, epoch: int, term: str, value: float, split: str = "train") -> None:
        self.epoch, self.term, self.value, self.split = epoch, term, value, split
        super().__init__(f"non-finite {split} loss term {term!r} = {value} at epoch {epoch}")


@dataclass(frozen=True)
class SplitTensors:
    """A dataset split (or a batch of one) as float32 tensors; ``label`` None without action labels."""

    target: torch.Tensor
    ee: torch.Tensor
    q: torch.Tensor
    label: torch.Tensor | None

    def __len__(self) -> int:
        return len(self.q)

    def rows(self, index: slice | torch.Tensor) -> SplitTensors:
        label = None if self.label is None else self.label[index]
        return SplitTensors(self.target[index], self.ee[index], self.q[index], label)


def split_tensors(dataset: IKDataset) -> SplitTensors:
    """``dataset``'s arrays (one split of it, usually) as a :class:`SplitTensors`."""

    def t(x: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(np.ascontiguousarray(x), dtype=torch.float32)

    label = None if dataset.action is None else t(dataset.action)
    return SplitTensors(t(dataset.target), t(dataset.ee), t(dataset.q), label)


def objective(
    model: LatentModel,
    batch: SplitTensors,
    config: LatentConfig,
    lengths: torch.Tensor | float = 1.0,
    generator: torch.Generator | None = None,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """The training objective on ``batch`` and its terms (see the module docstring).

    A model with a latent samples ``z`` in training mode (the noise from ``generator``) and uses ``mu`` in
    eval mode.
    """

    def draw_noise(mu: torch.Tensor) -> torch.Tensor:
        return torch.randn(mu.shape, generator=generator, dtype=mu.dtype, device=mu.device)

    outputs = latent_kind(model.kind).objective_outputs
    with autocast(config):
        out = outputs(model, batch.target, batch.ee, batch.q, draw_noise if model.training else None)
        return objective_terms(out.action, out.mu, out.log_sigma, batch, config, lengths)


def objective_terms(
    action: torch.Tensor,
    mu: torch.Tensor | None,
    log_sigma: torch.Tensor | None,
    batch: SplitTensors,
    config: LatentConfig,
    lengths: torch.Tensor | float = 1.0,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """The objective of a model's output on ``batch`` (``mu`` and ``log_sigma`` None: supervised).

    Computed in float32 (the model's matmuls may run in bfloat16, ``LatentConfig.precision``)."""
    action = action.float()
    reconstruction, terms = ik_loss(
        batch.target, action, batch.q, batch.label,
        distance_weight=config.distance_loss_weight, imitation_weight=config.effective_imitation_weight,
        lengths=lengths,
    )  # fmt: skip
    loss = config.reconstruction_loss_weight * reconstruction
    terms["reconstruction"] = reconstruction
    if mu is not None:
        assert log_sigma is not None  # a VAE gives both
        mu, log_sigma = mu.float(), log_sigma.float()
        kl = kl_divergence(mu, log_sigma)
        loss = loss + config.kl_loss_weight * kl
        terms["kl"] = kl
        terms["log_sigma"] = log_sigma.mean()
    terms["loss"] = loss
    return loss, terms


def autocast(config: LatentConfig):
    """The matmuls in bfloat16 (float32 weights, losses and optimiser) when ``config.precision`` says so."""
    return torch.autocast("cpu", dtype=torch.bfloat16, enabled=config.precision == "bfloat16")


_GUARD_ORDER = ("distance", "imitation", "kl", "log_sigma", "reconstruction", "loss")
"""The non-finite guard names the first bad term in this order: the parts before their sums."""


def check_finite(terms: Mapping[str, float | torch.Tensor], epoch: int, split: str) -> None:
    """Raise :class:`NonFiniteLossError` for the first NaN / infinite term (in ``_GUARD_ORDER``)."""
    for k in _GUARD_ORDER:
        if k in terms:
            term = terms[k]
            value = float(term.detach()) if isinstance(term, torch.Tensor) else float(term)
            if not math.isfinite(value):
                raise NonFiniteLossError(epoch, k, value, split)


@torch.no_grad()
def evaluate_model(
    model: LatentModel, split: SplitTensors, config: LatentConfig, lengths: torch.Tensor | float = 1.0
) -> dict[str, float]:
    """The objective's terms on a whole split, in eval mode (``z = mu``); the mode is restored."""
    was_training = model.training
    model.eval()
    try:
        _, terms = objective(model, split, config, lengths)
    finally:
        model.train(was_training)
    return {k: float(v) for k, v in terms.items()}
