"""SAC actors that act through a frozen latent model (thesis Sec. 4.1, Table 9.3; docs/thesis.md §5, §8.3).

Both sample a low-dimensional output ``y`` with a tanh-squashed Gaussian policy and map it,
with a frozen pre-trained network, to the N joint actions the environment receives:

* :class:`LatentActor` (the thesis's "LatentActor"): ``y`` is a latent action of the VAE's
  latent dimension, ``z = latent_scale * y``; the frozen CVAE decoder maps ``(z, ee, q)`` (through
  the features it was trained on, ``ikrl.latent.models``) to N raw outputs and a tanh makes them
  joint actions in (-1, 1)^N (the decoder's own post-processor is bypassed: SAC applies its own
  tanh, docs/thesis.md §4).
* :class:`SuperActor` (the thesis's "SuperActor"): ``y`` is a desired end-effector position,
  ``p = position_scale * y`` with ``position_scale`` = the arm's reach, so ``p`` covers the
  square around the workspace; the frozen supervised regressor maps ``(p, ee, q)`` to N raw
  outputs, then tanh.

The log-probability (docs/thesis.md §8.3). ``forward`` returns ``log pi(y | s)``, the density of what the
policy samples, with the tanh correction over *y's own* dimensions: exactly
``squashed_gaussian_log_prob`` of the plain actor, over ``output_dim = latent_dim`` (or 2)
dimensions. Everything after ``y`` -- the fixed scale, the frozen network, the last tanh -- is a
deterministic map ``a = g(y, s)`` from a low-dimensional sample to the N-D env action; the N-D
action has no density of its own (it lies on a latent_dim-dimensional surface), so the entropy SAC
regularises is that of ``y``, and ``target_entropy="auto"`` is ``-output_dim``. The critics see
``(s, a)``, so ``Q(s, g(y, s))`` is a critic of the latent action through ``g``; the SAC update
needs no special case. (The thesis summed the tanh correction over the N decoded dimensions
while the density was over the latent: a log-probability of nothing that was sampled.)

Frozen means: the latent model is a submodule whose parameters have ``requires_grad = False``
(the agent builds its optimiser from trainable parameters only), it stays in eval mode whatever
``train()`` is called with, and gradients still flow *through* it into the policy. Its weights
travel in the SAC checkpoint's state dict, so a checkpoint is self-contained.

The training loops act through the numpy form of ``g`` (``ikrl.sac.numpy_acting.NumpyFrozenModel``,
tested against :meth:`_FrozenModelActor.env_action`), which each kind's function here builds
(:func:`vae_numpy_form`, :func:`regressor_numpy_form`).

Each latent model kind's record (``ikrl.latent.kinds``) names its actor class here;
:func:`frozen_model_actor_factory` builds the actor of a checkpoint's kind through
:meth:`_FrozenModelActor.around_frozen_model`, which every such class implements.
"""

from __future__ import annotations

import os
from typing import Any, ClassVar

import numpy as np
import torch
from torch import nn

from ikrl.env import OBS_ANGLES, OBS_END_EFFECTOR
from ikrl.latent.kinds import latent_kind
from ikrl.latent.models import CVAE, Regressor, goal_features, state_features_numpy
from ikrl.sac.config import SACConfig
from ikrl.sac.numpy_acting import NumpyFrozenModel, NumpyMLP
from ikrl.sac.policies import Actor, SquashedGaussian, register_actor


class _FrozenModelActor(Actor):
    """The shared part: a policy over ``output_dim`` dims, a scale, a frozen network, a tanh.

    Subclasses set ``actor_type`` (and ``needs_position_scale``), build ``self.model`` and implement
    ``_raw_action(scaled_y, obs)`` and :meth:`around_frozen_model`.
    """

    model: nn.Module
    needs_position_scale: ClassVar[bool] = False
    """Whether the policy's output is scaled by the arm's reach (``position_scale``)."""

    def _setup(
        self,
        obs_dim: int,
        action_dim: int,
        output_dim: int,
        scale: float,
        hidden: tuple[int, ...] | list[int],
        activation: str,
        log_std_min: float,
        log_std_max: float,
        *,
        kwargs: dict[str, Any],
    ) -> None:
        """Build the policy and freeze the model; ``kwargs``: the subclass's own constructor arguments
        (its model's hparams, its scale's name), merged into what ``init_kwargs`` returns."""
        self.obs_dim, self.action_dim, self.output_dim = int(obs_dim), int(action_dim), int(output_dim)
        if self.obs_dim != 4 + self.action_dim:
            raise ValueError(
                f"observations of an N = {self.action_dim} arm have {4 + self.action_dim} entries, got {obs_dim}"
            )
        if not scale > 0:
            raise ValueError(f"the scale of the policy's output must be > 0, got {scale}")
        self.scale = float(scale)
        self.policy = SquashedGaussian(obs_dim, output_dim, hidden, activation, log_std_min, log_std_max)
        self.model.requires_grad_(False)
        self.model.eval()
        self._kwargs = {
            "obs_dim": self.obs_dim, "action_dim": self.action_dim, **kwargs, "hidden": [int(h) for h in hidden],
            "activation": activation, "log_std_min": float(log_std_min), "log_std_max": float(log_std_max),
        }  # fmt: skip

    @classmethod
    def _around(cls, model: nn.Module, obs_dim: int, config: SACConfig, *args: Any, source: dict[str, Any] | None):
        """An actor around a copy of ``model``'s weights (the caller's model is not touched);
        ``args``: what the subclass's constructor takes between the model's hparams and ``hidden``."""
        actor = cls(
            obs_dim, model.n_joints, model.hparams, *args, config.actor_hidden,
            config.activation, config.log_std_min, config.log_std_max, source,
        )  # fmt: skip
        actor.model.load_state_dict(model.state_dict())
        return actor

    @classmethod
    def around_frozen_model(
        cls, model: nn.Module, obs_dim: int, config: SACConfig, position_scale: float | None, source: dict[str, Any]
    ) -> _FrozenModelActor:
        """The actor :func:`frozen_model_actor_factory` makes around ``model`` (a copy of its weights)."""
        raise NotImplementedError

    def init_kwargs(self) -> dict[str, Any]:
        return dict(self._kwargs)

    def train(self, mode: bool = True) -> _FrozenModelActor:
        super().train(mode)
        self.model.eval()  # frozen: never in training mode
        return self

    def _raw_action(self, scaled: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def env_action(self, y: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        """The deterministic map g(y, s): the policy's output y in (-1, 1)^d -> joint actions (-1, 1)^N."""
        return torch.tanh(self._raw_action(y * self.scale, obs))

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        y, log_prob = self.policy(obs)
        return self.env_action(y, obs), log_prob

    def deterministic(self, obs: torch.Tensor) -> torch.Tensor:
        return self.env_action(self.policy.mode(obs), obs)

    def set_generator(self, generator: torch.Generator | None) -> None:
        self.policy.generator = generator


@register_actor
class LatentActor(_FrozenModelActor):
    """SAC policy over the latent space of a frozen CVAE decoder (see the module docstring).

    ``vae`` holds the CVAE's constructor arguments (its checkpoint's ``metadata["model"]``);
    the weights come with ``load_state_dict`` or :meth:`from_model`. ``source`` records where
    the decoder came from (checkpoint path, seed, epoch, validation loss), for provenance only.
    """

    actor_type = "latent"
    model: CVAE

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        vae: dict[str, Any],
        latent_scale: float = 1.0,
        hidden: tuple[int, ...] | list[int] = (128, 128),
        activation: str = "relu",
        log_std_min: float = -5.0,
        log_std_max: float = 2.0,
        source: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        self.model = CVAE(**vae)
        if self.model.n_joints != int(action_dim):
            raise ValueError(f"the VAE decodes N = {self.model.n_joints} joint actions, the arm has N = {action_dim}")
        kwargs = {"vae": dict(self.model.hparams), "latent_scale": float(latent_scale), "source": dict(source or {})}
        self._setup(
            obs_dim, action_dim, self.model.latent_dim, latent_scale, hidden, activation, log_std_min, log_std_max,
            kwargs=kwargs,
        )  # fmt: skip

    @classmethod
    def from_model(
        cls, model: CVAE, obs_dim: int, config: SACConfig, source: dict[str, Any] | None = None
    ) -> LatentActor:
        """A LatentActor around a copy of ``model``'s weights (the caller's model is not touched)."""
        return cls._around(model, obs_dim, config, config.latent_scale, source=source)

    @classmethod
    def around_frozen_model(cls, model, obs_dim, config, position_scale, source) -> LatentActor:
        return cls.from_model(model, obs_dim, config, source)  # scaled by config.latent_scale, not the reach

    @property
    def latent_dim(self) -> int:
        return self.output_dim

    def _raw_action(self, scaled: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        return self.model.decode(scaled, obs[..., OBS_END_EFFECTOR], obs[..., OBS_ANGLES], postprocess=False)


@register_actor
class SuperActor(_FrozenModelActor):
    """SAC policy over desired end-effector positions, mapped by a frozen supervised regressor.

    ``regressor`` holds the Regressor's constructor arguments; ``position_scale`` is the arm's
    reach (the policy's y in (-1, 1)^2 becomes p = reach * y).
    """

    actor_type = "super"
    model: Regressor
    needs_position_scale = True

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        regressor: dict[str, Any],
        position_scale: float,
        hidden: tuple[int, ...] | list[int] = (128, 128),
        activation: str = "relu",
        log_std_min: float = -5.0,
        log_std_max: float = 2.0,
        source: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        self.model = Regressor(**regressor)
        if self.model.n_joints != int(action_dim):
            raise ValueError(
                f"the regressor predicts N = {self.model.n_joints} joint actions, the arm has N = {action_dim}"
            )
        kwargs = {
            "regressor": dict(self.model.hparams), "position_scale": float(position_scale), "source": dict(source or {}),
        }  # fmt: skip
        self._setup(obs_dim, action_dim, 2, position_scale, hidden, activation, log_std_min, log_std_max, kwargs=kwargs)

    @classmethod
    def from_model(
        cls,
        model: Regressor,
        obs_dim: int,
        config: SACConfig,
        position_scale: float,
        source: dict[str, Any] | None = None,
    ) -> SuperActor:
        """A SuperActor around a copy of ``model``'s weights."""
        return cls._around(model, obs_dim, config, float(position_scale), source=source)

    @classmethod
    def around_frozen_model(cls, model, obs_dim, config, position_scale, source) -> SuperActor:
        return cls.from_model(model, obs_dim, config, float(position_scale), source)

    def _raw_action(self, scaled: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        return self.model.predict(scaled, obs[..., OBS_END_EFFECTOR], obs[..., OBS_ANGLES], postprocess=False)


# ---- each kind's numpy form of its actor's map (its record in ikrl.latent.kinds names the function)


def vae_numpy_form(model: CVAE, scale: float) -> NumpyFrozenModel:
    """The CVAE's decoder on ``(z, state features)``, as ``CVAE.decode`` builds its input."""
    features = model.features

    def decoder_input(z: np.ndarray, ee: np.ndarray, q: np.ndarray) -> np.ndarray:
        return np.concatenate((z, state_features_numpy(ee, q, features)), axis=-1)

    return NumpyFrozenModel(NumpyMLP.from_sequential(model.decoder), scale, decoder_input)


def regressor_numpy_form(model: Regressor, scale: float) -> NumpyFrozenModel:
    """The regressor's net on ``(goal features, state features)``, as ``Regressor.predict`` builds its input."""
    features = model.features

    def regressor_input(target: np.ndarray, ee: np.ndarray, q: np.ndarray) -> np.ndarray:
        return np.concatenate((goal_features(target, ee, features), state_features_numpy(ee, q, features)), axis=-1)

    return NumpyFrozenModel(NumpyMLP.from_sequential(model.net), scale, regressor_input)


def frozen_model_actor_factory(
    checkpoint: str | os.PathLike,
    *,
    kind: str,
    n_joints: int,
    latent_dim: int | None = None,
    position_scale: float | None = None,
    segment_length: float | None = None,
):
    """An ``ActorFactory`` for ``train_sac`` around the latent-model checkpoint at ``checkpoint``.

    The checkpoint is loaded (``weights_only``) and checked *now*, before any training: its kind,
    N and latent dimension must be the ones asked for, and (given ``segment_length``, the SAC
    arm's) its dataset's arm must have those segments, else ValueError naming the file.
    The actor is the kind's ``actor_class`` (``ikrl.latent.kinds``): "vae" -> :class:`LatentActor`
    (needs ``latent_dim``); "supervised" -> :class:`SuperActor` (needs ``position_scale``, the arm's reach).
    """
    from ikrl.latent.checkpoint import load_latent_model

    record = latent_kind(kind)
    actor_class: type[_FrozenModelActor] = record.actor_class  # a kind's actor class is one of these
    if record.has_latent_dim and latent_dim is None:
        raise ValueError(f"a {actor_class.__name__} needs the model's latent_dim")
    if actor_class.needs_position_scale and position_scale is None:
        raise ValueError(f"a {actor_class.__name__} needs position_scale (the arm's reach)")
    path = os.fspath(checkpoint)
    if not os.path.exists(path):
        raise FileNotFoundError(f"latent-model checkpoint {path} does not exist")
    model, metadata = load_latent_model(
        path, expect_kind=kind, expect_n_joints=int(n_joints),
        expect_latent_dim=latent_dim if record.has_latent_dim else None,
    )  # fmt: skip
    trained_on = (metadata.get("dataset") or {}).get("segment_lengths")
    if segment_length is not None and trained_on is not None:
        if not np.allclose(trained_on, float(segment_length), rtol=1e-9, atol=0.0):
            raise ValueError(
                f"{path}: the latent model was trained on an arm with segment lengths {trained_on}, "
                f"but the SAC arm has segment length {segment_length}"
            )
    source = {k: metadata.get(k) for k in ("kind", "loss", "n_joints", "latent_dim", "seed", "epoch", "val_loss")}
    source["checkpoint"] = path

    def make_actor(obs_dim: int, action_dim: int, config: SACConfig) -> Actor:
        if action_dim != model.n_joints:
            raise ValueError(f"{path}: the latent model is for N = {model.n_joints}, the arm has N = {action_dim}")
        return actor_class.around_frozen_model(model, obs_dim, config, position_scale, source)

    return make_actor
