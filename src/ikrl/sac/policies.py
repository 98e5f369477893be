"""Networks of SAC: the actor interface, the plain tanh-Gaussian actor, the fused twin Q critics.

The update (``ikrl.sac.agent``) only ever sees an :class:`Actor`:

* ``actor(obs) -> (env_action, log_prob)``: a reparameterised sample (differentiable with
  respect to the actor's trainable parameters) of the action the environment receives,
  shape (B, N), and the log-density, shape (B,), of *what the policy sampled*;
* ``actor.act(obs, deterministic)``: an action without autograd (the mean path when
  ``deterministic``);
* ``actor.output_dim``: the dimension of what the policy samples, for ``target_entropy="auto"``.

:class:`GaussianActor` (the thesis's "Actor") samples the joint actions themselves, so
``output_dim = N``. A later ``LatentActor`` samples a latent ``z`` (``output_dim = latent_dim``)
and maps ``(z, p_current, q)`` through a frozen decoder and a tanh to the N joint actions; a
``SuperActor`` samples a 2-D desired position (``output_dim = 2``) and maps it through a frozen
regressor and a tanh. Both reuse :class:`SquashedGaussian` for the sample and its log-density
(over the latent / position, with the tanh correction over *those* dimensions, docs/thesis.md §8.3), keep
the frozen model as a submodule with ``requires_grad = False`` (the agent optimises only trainable
parameters; the frozen weights still travel in the checkpoint's state dict), and register
themselves with :func:`register_actor` so checkpoints can rebuild them.

These are the readable torch networks; they do not decide how the training loops act. The loops
act through the numpy forms of the same networks where those exist (``ikrl.sac.numpy_acting``,
tested against these), else through ``forward``.
"""

from __future__ import annotations

import abc
import itertools
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, ClassVar, cast

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ikrl.sac.config import SACConfig
from ikrl.sac.critic_features import CriticFeatures, critic_features

if TYPE_CHECKING:
    from ikrl.env import PlanarArmConfig

_LOG2 = math.log(2.0)
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)

_ACTIVATION_FNS: dict[str, Callable[[torch.Tensor], torch.Tensor]] = {
    "relu": F.relu,
    "tanh": torch.tanh,
    "elu": F.elu,
    "leaky_relu": F.leaky_relu,
}


class MLP(nn.Module):
    """in_dim -> hidden[0] -> ... -> out_dim of ``nn.Linear`` layers, the activation after every hidden one.

    ``forward`` calls ``F.linear`` on the layers' weights directly instead of going through each
    submodule's ``__call__`` (hooks machinery): with 32-row batches that overhead is a measurable
    share of the update and of acting.
    """

    def __init__(self, in_dim: int, hidden: tuple[int, ...] | list[int], out_dim: int, activation: str = "relu"):
        super().__init__()
        sizes = [int(in_dim), *(int(h) for h in hidden), int(out_dim)]
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in itertools.pairwise(sizes))
        self.activation = activation
        self._act = _ACTIVATION_FNS[activation]

    @property
    def linears(self) -> Sequence[nn.Linear]:
        """``layers`` as what they are, ``nn.Linear`` modules (a ``ModuleList`` is typed by ``nn.Module``)."""
        return cast("Sequence[nn.Linear]", self.layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        *hidden, last = self.linears
        for layer in hidden:
            x = self._act(F.linear(x, layer.weight, layer.bias))
        return F.linear(x, last.weight, last.bias)


def tanh_log_abs_det_jacobian(u: torch.Tensor) -> torch.Tensor:
    """log(1 - tanh(u)^2), elementwise, in the stable form 2 (log 2 - u - softplus(-2u)).

    The naive ``log(1 - tanh(u)**2)`` is -inf once tanh(u) rounds to +-1 (|u| > ~9 in float32);
    this form stays finite (about -2|u| + 2 log 2) for any finite u.
    """
    return 2.0 * (_LOG2 - u - F.softplus(-2.0 * u))


def squashed_gaussian_log_prob(noise: torch.Tensor, log_std: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Log-density of ``tanh(u)``, ``u = mean + exp(log_std) * noise``, summed over the last axis.

    Per dimension, ``log N(u; mean, std) = -noise^2/2 - log_std - log(2 pi)/2`` minus the tanh
    correction ``log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u))`` (eq. 3.22's adaptation,
    Haarnoja et al. 2018, App. C). Collected, that is
    ``-[(log_std + noise^2/2) - 2 (u + softplus(-2u))] - (log(2 pi)/2 + 2 log 2)``,
    which this evaluates in 6 tensor ops instead of 11 (the update is op-overhead bound).
    """
    gaussian_part = torch.addcmul(log_std, noise, noise, value=0.5)  # log_std + noise^2 / 2
    jacobian_part = F.softplus(-2.0 * u) + u  # (2 log 2 - log(1 - tanh(u)^2)) / 2
    per_dim_sum = torch.sub(gaussian_part, jacobian_part, alpha=2.0).sum(-1)
    return torch.rsub(per_dim_sum, -noise.shape[-1] * (_HALF_LOG_2PI + 2.0 * _LOG2))


class TanhGaussianHead(nn.Module):
    """What a tanh-squashed diagonal Gaussian policy does with its network's output, whatever the network:
    the mean and the bounded log std (``mean_and_log_std``) and the mode. Its subclasses:
    :class:`SquashedGaussian` (one MLP) and the population's ``ikrl.sac.stacked.StackedPolicy`` (an ensemble,
    whose ``forward`` takes the noise too).

    The log standard deviation is bounded smoothly: ``log_std = min + (max - min)(tanh(x) + 1)/2``
    with the raw output x, so std lies in [e^min, e^max] and the gradient never dies (a hard clamp
    would cut it).
    """

    net: nn.Module  # input -> (..., 2 out_dim): the mean, then the raw log std
    out_dim: int
    log_std_min: float
    log_std_max: float

    def mean_and_log_std(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, raw = self.net(x).chunk(2, dim=-1)
        # log_std_min + (log_std_max - log_std_min) * (tanh(raw) + 1) / 2, in two ops
        half_range = 0.5 * (self.log_std_max - self.log_std_min)
        return mean, torch.tanh(raw).mul(half_range).add(self.log_std_min + half_range)

    def mode(self, x: torch.Tensor) -> torch.Tensor:
        """The deterministic output tanh(mean)."""
        return torch.tanh(self.mean_and_log_std(x)[0])


class SquashedGaussian(TanhGaussianHead):
    """An MLP from an input to a diagonal Gaussian over ``out_dim`` dimensions, squashed by tanh
    (:class:`TanhGaussianHead`; log std bounds default [-5, 2]: std in [0.0067, 7.4])."""

    net: MLP

    def __init__(
        self,
        in_dim: int,
        out_dim: int,
        hidden: tuple[int, ...] | list[int] = (128, 128),
        activation: str = "relu",
        log_std_min: float = -5.0,
        log_std_max: float = 2.0,
    ) -> None:
        super().__init__()
        self.in_dim, self.out_dim = int(in_dim), int(out_dim)
        self.net = MLP(in_dim, tuple(hidden), 2 * out_dim, activation)
        self.log_std_min, self.log_std_max = float(log_std_min), float(log_std_max)
        self.generator: torch.Generator | None = None  # the noise source; None = torch's global RNG

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparameterised sample ``tanh(mean + std * noise)`` (B, out_dim) and its log-density (B,)."""
        mean, log_std = self.mean_and_log_std(x)
        noise = torch.randn(mean.shape, generator=self.generator, dtype=mean.dtype, device=mean.device)
        u = torch.addcmul(mean, log_std.exp(), noise)
        return torch.tanh(u), squashed_gaussian_log_prob(noise, log_std, u)


ACTOR_TYPES: dict[str, type[Actor]] = {}


def register_actor(cls: type[Actor]) -> type[Actor]:
    """Class decorator: make an actor type known to checkpoints under ``cls.actor_type``."""
    name = cls.actor_type
    if name in ACTOR_TYPES and ACTOR_TYPES[name] is not cls:
        raise ValueError(f"actor type {name!r} is already registered by {ACTOR_TYPES[name].__qualname__}")
    ACTOR_TYPES[name] = cls
    return cls


class Actor(nn.Module, abc.ABC):
    """What the SAC update needs from a policy (see the module docstring).

    Subclasses set ``actor_type`` (the checkpoint's name for them), ``obs_dim``, ``action_dim``
    (N, what the env receives) and ``output_dim`` (what the policy samples), implement
    ``forward`` and ``deterministic``, and ``init_kwargs`` (plain values that rebuild them:
    ``cls(**init_kwargs())`` followed by ``load_state_dict``).
    """

    actor_type: ClassVar[str]
    obs_dim: int
    action_dim: int
    output_dim: int

    @abc.abstractmethod
    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, obs_dim) -> env action (B, action_dim) in (-1, 1), log-prob (B,) of the sampled output."""

    @abc.abstractmethod
    def deterministic(self, obs: torch.Tensor) -> torch.Tensor:
        """(B, obs_dim) -> the evaluation action (B, action_dim): the policy's mean mapped like a sample."""

    @abc.abstractmethod
    def init_kwargs(self) -> dict[str, Any]:
        """Constructor arguments (plain Python values) for rebuilding this actor from a checkpoint."""

    @abc.abstractmethod
    def set_generator(self, generator: torch.Generator | None) -> None:
        """Draw the sampling noise from ``generator`` (None: torch's global RNG)."""

    def env_action(self, y: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        """The deterministic map from what the policy sampled, y (..., output_dim), to the env's
        actions (..., action_dim): the identity for an actor that samples the joint actions."""
        return y

    def act(self, obs: torch.Tensor, deterministic: bool = False) -> torch.Tensor:
        """An env action without autograd: sampled, or the mean path when ``deterministic``."""
        with torch.inference_mode():
            return self.deterministic(obs) if deterministic else self(obs)[0]


@register_actor
class GaussianActor(Actor):
    """The plain SAC actor (the thesis's "Actor"): a tanh-squashed Gaussian over the N joint actions.

    Observation (4 + N) -> MLP (Table 9.3: [128, 128] ReLU) -> mean and bounded log-std of N
    dimensions; the action is tanh(mean + std * noise) in (-1, 1)^N, the env's action space in the
    "strategic" mode (Table 9.1: rescale actions off, bounds [-1, 1]).
    """

    actor_type = "gaussian"

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        hidden: tuple[int, ...] | list[int] = (128, 128),
        activation: str = "relu",
        log_std_min: float = -5.0,
        log_std_max: float = 2.0,
    ) -> None:
        super().__init__()
        self.obs_dim, self.action_dim, self.output_dim = int(obs_dim), int(action_dim), int(action_dim)
        self.policy = SquashedGaussian(obs_dim, action_dim, hidden, activation, log_std_min, log_std_max)
        self._kwargs = {
            "obs_dim": self.obs_dim,
            "action_dim": self.action_dim,
            "hidden": [int(h) for h in hidden],
            "activation": activation,
            "log_std_min": float(log_std_min),
            "log_std_max": float(log_std_max),
        }

    @classmethod
    def from_config(cls, obs_dim: int, action_dim: int, config: SACConfig) -> GaussianActor:
        return cls(obs_dim, action_dim, config.actor_hidden, config.activation, config.log_std_min, config.log_std_max)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.policy(obs)

    def deterministic(self, obs: torch.Tensor) -> torch.Tensor:
        return self.policy.mode(obs)

    def init_kwargs(self) -> dict[str, Any]:
        return dict(self._kwargs)

    def set_generator(self, generator: torch.Generator | None) -> None:
        self.policy.generator = generator


class EnsembleMLP(nn.Module):
    """``n`` independent MLPs of one shape evaluated as one batched module.

    Weights are stacked, (n, in, out) per layer, and each layer is one ``baddbmm`` for all
    members, so the twin critics cost one kernel per layer instead of two. Initialisation
    matches ``nn.Linear`` (weights and biases U(-1/sqrt(fan_in), 1/sqrt(fan_in))) per member.
    """

    def __init__(
        self, n: int, in_dim: int, hidden: tuple[int, ...] | list[int], out_dim: int, activation: str = "relu"
    ) -> None:
        super().__init__()
        self.n = int(n)
        self.activation = activation
        self._act = _ACTIVATION_FNS[activation]
        sizes = [int(in_dim), *(int(h) for h in hidden), int(out_dim)]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for a, b in itertools.pairwise(sizes):
            bound = 1.0 / math.sqrt(a)
            self.weights.append(nn.Parameter(torch.empty(self.n, a, b).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(self.n, 1, b).uniform_(-bound, bound)))
        # Plain lists of the same Parameter objects: iterating a ParameterList goes through its
        # __getitem__ per layer, a cost paid on every forward pass.
        # (deepcopy maps them to the copy's parameters through its memo; load_state_dict copies in place.)
        self._layers = (list(self.weights), list(self.biases))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, in) shared by all members, or (n, B, in) per member -> (n, B, out)."""
        if x.dim() == 2:
            x = x.expand(self.n, *x.shape)
        weights, biases = self._layers
        for w, b in zip(weights[:-1], biases[:-1]):
            x = self._act(torch.baddbmm(b, x, w))
        return torch.baddbmm(biases[-1], x, weights[-1])


def critic_input(obs: torch.Tensor, action: torch.Tensor, features: nn.Module | None) -> torch.Tensor:
    """What a critic's MLP sees: concat(obs, action[, features(obs, action)]), (..., o + N [+ features.width]).
    One function for the single-seed critics (:class:`TwinQ`) and the population's (``ikrl.sac.stacked``)."""
    if features is None:
        return torch.cat((obs, action), dim=-1)
    return torch.cat((obs, action, features(obs, action)), dim=-1)


class TwinQ(nn.Module):
    """The twin (clipped double-Q) critics Q_j(s, a), j = 0, 1, on concat(obs, action[, features(obs, action)]).

    Each critic is an MLP (obs_dim + action_dim [+ features.width]) -> hidden -> 1 (default [128, 128]
    ReLU, ``SACConfig.critic_hidden``); both live in one :class:`EnsembleMLP`. ``features``: None (the
    thesis's input), or a module of what else the critics see (``SACConfig.critic_features``,
    ``ikrl.sac.critic_features``). ``forward`` returns (n_critics, B). A learned forward model among the features
    is a submodule (its weights travel in the state dict) but not one of the critics' trainable parameters:
    ``net`` holds those, and the agent trains the model by its own loss.
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        hidden: tuple[int, ...] | list[int] = (128, 128),
        activation: str = "relu",
        n_critics: int = 2,
        features: CriticFeatures | None = None,
    ) -> None:
        super().__init__()
        self.obs_dim, self.action_dim, self.n_critics = int(obs_dim), int(action_dim), int(n_critics)
        self.features: CriticFeatures | None = features
        width = 0 if features is None else int(features.width)
        self.net = EnsembleMLP(n_critics, obs_dim + action_dim + width, hidden, 1, activation)

    @classmethod
    def from_config(
        cls, obs_dim: int, action_dim: int, config: SACConfig, env_config: PlanarArmConfig | None = None
    ) -> TwinQ:
        """The critics ``config`` describes; ``env_config`` (the arm) is needed for kinematic or learned features."""
        features = critic_features(config.critic_features, env_config, config.model_hidden, config.model_input)
        return cls(obs_dim, action_dim, config.critic_hidden, config.activation, features=features)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.net(critic_input(obs, action, self.features)).squeeze(-1)

    def min_q(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """min_j Q_j(s, a), shape (B,)."""
        return self(obs, action).amin(0)


class DeterministicPolicy:
    """numpy in, numpy out: ``policy(obs)`` with obs (B, obs_dim) or (obs_dim,) -> tanh(mean) actions."""

    def __init__(self, actor: Actor) -> None:
        self.actor = actor.eval()
        self.n_joints = actor.action_dim
        self.obs_dim = actor.obs_dim

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        if obs.shape[-1:] != (self.obs_dim,) or obs.ndim not in (1, 2):
            expected = f"(B, {self.obs_dim}) or ({self.obs_dim},)"
            raise ValueError(f"expected observations of shape {expected}, got {obs.shape}")
        batch = obs[None] if obs.ndim == 1 else obs
        action = self.actor.act(torch.from_numpy(batch), deterministic=True).numpy()
        return action[0] if obs.ndim == 1 else action
