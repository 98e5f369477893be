"""The latent action models (thesis Sec. 4.1, 4.5, Table 4.1, Table 9.2; docs/thesis.md §4).

* :class:`CVAE`, a conditional VAE. Encoder: ``x = p_target`` (2) with the condition
  ``c = (p_current, q)`` (2+N) -> hidden [128, 128] ReLU -> ``mu``, ``log_sigma`` (latent_dim
  each). Decoder: ``(z, c)`` -> hidden [256, 256] ReLU -> N, then the :class:`PostProcessor`.
  In training mode ``z = mu + sigma * eps`` (reparameterised, eps ~ N(0, I)); in eval mode,
  or with ``sample=False``, ``z = mu`` (docs/thesis.md §8.5: the thesis's VAE never sampled).
* :class:`Regressor`, the supervised model: ``s = (p_target, p_current, q)`` (4+N with raw features) ->
  hidden [256, 256] ReLU -> N -> the :class:`PostProcessor` (tanh).
* :class:`PostProcessor`: tanh scaled to [min, max] (thesis: [-1, 1], i.e. plain tanh),
  on while the model is trained, switchable off (``enabled=False`` or per call
  ``postprocess=False``) for SAC, whose policy applies its own tanh.
* :func:`vae_outputs`, :func:`regressor_outputs`: what the training objective (``ikrl.latent.objective``)
  reads of a model of each kind (:class:`ModelOutputs`), beside the class (each kind's record in
  ``ikrl.latent.kinds`` names its function).

What the networks see is the model's ``features`` (a constructor argument, stored in its hparams):

* ``"raw"`` (default; Table 4.1): the observation parts as they are, angles in [0, 2*pi) and
  positions in the arm's units: goal ``target`` (2), state ``(ee, q)`` (2+N).
* ``"relative"`` (not in the thesis): goal ``target - ee`` (2), state ``(cos q, sin q)`` (2N).
  What an action must do depends only on the target's offset from the end effector and on the
  segments' headings, and the arm's geometry is sums of cos and sin of the (absolute) angles;
  with raw angles the network must learn that trigonometry itself, and at N >= 10 it does
  not generalise (docs/latent-models.md, "Latent-model inputs": measured raw vs relative).

The same functions serve training and the SAC actors (:func:`goal_features`,
:func:`state_features` and its numpy twin), so a frozen model sees what it was trained on.
Inputs are float32, any leading batch shape. The entry points the actors call:
``CVAE.decode(z, ee, q, postprocess=...)`` and ``Regressor.predict(target, ee, q,
postprocess=...)``; both are differentiable in every input.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple, cast

import numpy as np
import torch
from torch import nn

from ikrl.latent.kinds import latent_kind

if TYPE_CHECKING:
    from ikrl.latent.config import LatentConfig

ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}
FEATURES = ("raw", "relative")
"""What the networks see of (target, ee, q); see the module docstring."""


def check_features(features: str) -> str:
    if features not in FEATURES:
        raise ValueError(f"unknown latent-model features {features!r}; expected one of {FEATURES}")
    return features


def state_dim(features: str, n_joints: int) -> int:
    """Width of :func:`state_features` for an N-joint arm."""
    return 2 + n_joints if check_features(features) == "raw" else 2 * n_joints


def goal_features(target, ee, features: str):
    """The goal part (2): the target itself ("raw") or its offset from the end effector ("relative").

    Tensors or numpy arrays alike (the actors' numpy acting path uses it too)."""
    return target if features == "raw" else target - ee


def state_features(ee: torch.Tensor, q: torch.Tensor, features: str) -> torch.Tensor:
    """The state part: ``(ee, q)`` ("raw") or ``(cos q, sin q)`` ("relative")."""
    return torch.cat((ee, q) if features == "raw" else (torch.cos(q), torch.sin(q)), dim=-1)


def network_input(target: torch.Tensor, ee: torch.Tensor, q: torch.Tensor, features: str) -> torch.Tensor:
    """``(goal, state)`` side by side: the CVAE encoder's and the regressor's input."""
    return torch.cat((goal_features(target, ee, features), state_features(ee, q, features)), dim=-1)


def state_features_numpy(ee: np.ndarray, q: np.ndarray, features: str) -> np.ndarray:
    """:func:`state_features` for one numpy observation (the actors' acting path)."""
    return np.concatenate((ee, q) if features == "raw" else (np.cos(q), np.sin(q)), axis=-1)


def mlp(in_dim: int, hidden: Sequence[int], out_dim: int, activation: str = "relu") -> nn.Sequential:
    """Linear layers ``in_dim -> hidden... -> out_dim`` with ``activation`` between them."""
    if activation not in ACTIVATIONS:
        raise ValueError(f"unknown activation {activation!r}; expected one of {sorted(ACTIVATIONS)}")
    layers: list[nn.Module] = []
    width = in_dim
    for size in hidden:
        layers += [nn.Linear(width, int(size)), ACTIVATIONS[activation]()]
        width = int(size)
    layers.append(nn.Linear(width, out_dim))
    return nn.Sequential(*layers)


class PostProcessor(nn.Module):
    """``min + (max - min) * (tanh(x) + 1) / 2``; the identity when disabled."""

    def __init__(self, enabled: bool = True, action_min: float = -1.0, action_max: float = 1.0) -> None:
        super().__init__()
        if not action_min < action_max:
            raise ValueError(f"action_min must be < action_max, got {action_min} and {action_max}")
        self.enabled = bool(enabled)
        self.action_min = float(action_min)
        self.action_max = float(action_max)

    def forward(self, x: torch.Tensor, enabled: bool | None = None) -> torch.Tensor:
        if not (self.enabled if enabled is None else enabled):
            return x
        return self.action_min + (self.action_max - self.action_min) * (torch.tanh(x) + 1.0) / 2.0

    def extra_repr(self) -> str:
        return f"enabled={self.enabled}, min={self.action_min}, max={self.action_max}"


class VAEOutput(NamedTuple):
    action: torch.Tensor  # (..., N) decoded action (post-processed if enabled)
    mu: torch.Tensor  # (..., latent_dim)
    log_sigma: torch.Tensor  # (..., latent_dim), log of the standard deviation
    z: torch.Tensor  # (..., latent_dim), the latent the decoder received


class CVAE(nn.Module):
    """Conditional VAE: x = goal (2), condition c = state features; output N joint actions."""

    kind = "vae"  # its record in ikrl.latent.kinds

    def __init__(
        self,
        n_joints: int,
        latent_dim: int,
        encoder_hidden: Sequence[int] = (128, 128),
        decoder_hidden: Sequence[int] = (256, 256),
        activation: str = "relu",
        postprocess: bool = True,
        action_min: float = -1.0,
        action_max: float = 1.0,
        features: str = "raw",
    ) -> None:
        super().__init__()
        if n_joints < 1 or latent_dim < 1:
            raise ValueError(f"n_joints and latent_dim must be >= 1, got {n_joints} and {latent_dim}")
        self.n_joints = int(n_joints)
        self.latent_dim = int(latent_dim)
        self.features = check_features(features)
        self.hparams: dict[str, Any] = {
            "n_joints": self.n_joints,
            "latent_dim": self.latent_dim,
            "encoder_hidden": [int(h) for h in encoder_hidden],
            "decoder_hidden": [int(h) for h in decoder_hidden],
            "activation": activation,
            "postprocess": bool(postprocess),
            "action_min": float(action_min),
            "action_max": float(action_max),
            "features": self.features,
        }
        condition = state_dim(self.features, self.n_joints)
        self.encoder = mlp(2 + condition, encoder_hidden, 2 * self.latent_dim, activation)
        self.decoder = mlp(self.latent_dim + condition, decoder_hidden, self.n_joints, activation)
        self.postprocessor = PostProcessor(postprocess, action_min, action_max)

    @classmethod
    def from_config(cls, config: LatentConfig) -> CVAE:
        """A freshly initialised VAE of ``config`` (uses torch's global generator)."""
        latent_dim = cast(int, config.latent_dim)  # a VAE's config has one (LatentConfig checks it)
        return cls(config.n_joints, latent_dim, config.encoder_hidden, config.decoder_hidden,
                   **_common_arguments(config))  # fmt: skip

    def encode(self, target: torch.Tensor, ee: torch.Tensor, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(mu, log_sigma)`` of q(z | x = goal, c = state features)."""
        mu, log_sigma = self.encoder(network_input(target, ee, q, self.features)).chunk(2, dim=-1)
        return mu, log_sigma

    def decode(
        self, z: torch.Tensor, ee: torch.Tensor, q: torch.Tensor, postprocess: bool | None = None
    ) -> torch.Tensor:
        """Joint actions (..., N) of latent ``z`` under condition (ee, q).

        ``postprocess`` None follows ``self.postprocessor.enabled``; False returns the raw
        decoder output (the LatentActor applies its own tanh).
        """
        x = torch.cat((z, state_features(ee, q, self.features)), dim=-1)
        return self.postprocessor(self.decoder(x), postprocess)

    def forward(
        self,
        target: torch.Tensor,
        ee: torch.Tensor,
        q: torch.Tensor,
        sample: bool | None = None,
        generator: torch.Generator | None = None,
        postprocess: bool | None = None,
    ) -> VAEOutput:
        """Encode, draw z, decode. ``sample`` None means "sample in training mode, mu in eval mode"."""
        mu, log_sigma = self.encode(target, ee, q)
        if self.training if sample is None else sample:
            eps = torch.randn(mu.shape, generator=generator, dtype=mu.dtype, device=mu.device)
            z = mu + torch.exp(log_sigma) * eps
        else:
            z = mu
        return VAEOutput(self.decode(z, ee, q, postprocess), mu, log_sigma, z)


class Regressor(nn.Module):
    """Supervised model: (goal, state features) of (target, ee, q) -> N joint actions."""

    kind = "supervised"  # its record in ikrl.latent.kinds
    latent_dim = None

    def __init__(
        self,
        n_joints: int,
        hidden: Sequence[int] = (256, 256),
        activation: str = "relu",
        postprocess: bool = True,
        action_min: float = -1.0,
        action_max: float = 1.0,
        features: str = "raw",
    ) -> None:
        super().__init__()
        if n_joints < 1:
            raise ValueError(f"n_joints must be >= 1, got {n_joints}")
        self.n_joints = int(n_joints)
        self.features = check_features(features)
        self.hparams: dict[str, Any] = {
            "n_joints": self.n_joints,
            "hidden": [int(h) for h in hidden],
            "activation": activation,
            "postprocess": bool(postprocess),
            "action_min": float(action_min),
            "action_max": float(action_max),
            "features": self.features,
        }
        self.net = mlp(2 + state_dim(self.features, self.n_joints), hidden, self.n_joints, activation)
        self.postprocessor = PostProcessor(postprocess, action_min, action_max)

    @classmethod
    def from_config(cls, config: LatentConfig) -> Regressor:
        """A freshly initialised regressor of ``config`` (uses torch's global generator)."""
        return cls(config.n_joints, config.regressor_hidden, **_common_arguments(config))

    def predict(
        self, target: torch.Tensor, ee: torch.Tensor, q: torch.Tensor, postprocess: bool | None = None
    ) -> torch.Tensor:
        """Joint actions (..., N) for the desired position ``target`` from state (ee, q)."""
        return self.postprocessor(self.net(network_input(target, ee, q, self.features)), postprocess)

    def forward(
        self, target: torch.Tensor, ee: torch.Tensor, q: torch.Tensor, postprocess: bool | None = None
    ) -> torch.Tensor:
        return self.predict(target, ee, q, postprocess)


class ModelOutputs(NamedTuple):
    """What the objective reads of a model's output on a batch; ``mu`` and ``log_sigma`` None without a latent."""

    action: torch.Tensor
    mu: torch.Tensor | None
    log_sigma: torch.Tensor | None


NoiseDraw = Callable[[torch.Tensor], torch.Tensor]
"""``mu -> eps``: the reparameterisation noise for a latent ``mu`` (its shape, dtype and device)."""


# ---- each kind's objective outputs (its record in ikrl.latent.kinds names the function)


def vae_outputs(model: CVAE, target, ee, q, draw_noise: NoiseDraw | None) -> ModelOutputs:
    """Encode, ``z = mu + sigma * draw_noise(mu)`` (reparameterised; ``z = mu`` without ``draw_noise``), decode:
    the arithmetic of ``CVAE.forward``."""
    mu, log_sigma = model.encode(target, ee, q)
    z = mu if draw_noise is None else mu + torch.exp(log_sigma) * draw_noise(mu)
    return ModelOutputs(model.decode(z, ee, q), mu, log_sigma)


def regressor_outputs(model: Regressor, target, ee, q, draw_noise: NoiseDraw | None) -> ModelOutputs:
    """The regressor's action (it draws no noise)."""
    return ModelOutputs(model(target, ee, q), None, None)


LatentModel = CVAE | Regressor
"""A model of any kind of ``ikrl.latent.kinds.LATENT_KINDS`` (their model classes)."""


def build_model(kind: str, hparams: dict[str, Any]) -> LatentModel:
    """Rebuild a model from its ``kind`` and ``hparams`` (as stored in a checkpoint)."""
    return latent_kind(kind).model_class(**hparams)


def _common_arguments(config: LatentConfig) -> dict[str, Any]:
    """The constructor arguments every kind takes from a config: activation, post-processor, features."""
    return {"activation": config.activation, "postprocess": config.postprocess,
            "action_min": config.action_min, "action_max": config.action_max, "features": config.features}  # fmt: skip
