"""The latent-model criteria (thesis Sec. 4.4, eqs. 4.5-4.7; docs/thesis.md §4, §8.5).

All return scalar tensors, means over the batch (every leading dimension), and are
differentiable.

* :func:`imitation_loss` (eq. 4.5): ``mean_i wrap(y_i - x_i)^2``, the squared *wrapped*
  angle difference (an action of pi - d and one of -pi + d are 2d apart, not 2*pi - 2d).
* :func:`distance_loss` (eq. 4.6): ``|| p_target - FK(q + x) ||_2`` with the torch
  forward kinematics (absolute angles).
* :func:`ik_loss` (eq. 4.7): ``w_imi * L_imi + w_dist * L_dist``; the imitation term is
  left out when there is no label.
* :func:`kl_divergence`: ``KL(N(mu, diag sigma^2) || N(0, I))
  = 1/2 sum_k (mu_k^2 + sigma_k^2 - 1 - 2 log sigma_k)``, summed over the latent
  dimensions, averaged over the batch. (The thesis's closed form writes
  ``log(sum_k sigma_k^2)`` where ``sum_k log sigma_k^2`` is meant, and its code summed over
  the batch.)
"""

from __future__ import annotations

import torch

from ikrl.kinematics import forward_kinematics, wrap_to_pi


def imitation_loss(action: torch.Tensor, label: torch.Tensor) -> torch.Tensor:
    """Eq. 4.5: mean over joints (and batch) of ``wrap_to_pi(label - action)^2``."""
    return wrap_to_pi(label - action).square().mean()


def distance_loss(
    target: torch.Tensor, action: torch.Tensor, q: torch.Tensor, lengths: float | torch.Tensor = 1.0
) -> torch.Tensor:
    """Eq. 4.6: mean over the batch of ``|| target - FK(q + action) ||_2``."""
    return torch.linalg.vector_norm(target - forward_kinematics(q + action, lengths), dim=-1).mean()


def kl_divergence(mu: torch.Tensor, log_sigma: torch.Tensor) -> torch.Tensor:
    """KL of N(mu, sigma^2) to N(0, I), summed over the last dimension, mean over the rest."""
    return 0.5 * (mu.square() + torch.exp(2.0 * log_sigma) - 1.0 - 2.0 * log_sigma).sum(-1).mean()


def ik_loss(
    target: torch.Tensor,
    action: torch.Tensor,
    q: torch.Tensor,
    label: torch.Tensor | None = None,
    *,
    distance_weight: float = 1.0,
    imitation_weight: float = 0.0,
    lengths: float | torch.Tensor = 1.0,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Eq. 4.7. Returns ``(loss, terms)``; ``terms`` has ``distance`` and, with a label, ``imitation``.

    The imitation term enters the loss only when ``label`` is given and ``imitation_weight``
    is non-zero; it is reported in ``terms`` whenever a label is given.
    """
    distance = distance_loss(target, action, q, lengths)
    terms = {"distance": distance}
    loss = distance_weight * distance
    if label is not None:
        imitation = imitation_loss(action, label)
        terms["imitation"] = imitation
        if imitation_weight:
            loss = loss + imitation_weight * imitation
    return loss, terms
