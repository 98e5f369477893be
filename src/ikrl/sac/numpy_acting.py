"""The numpy acting path: the actors' forward passes in numpy, for acting in the environment.

The training loops act with one observation at a time (one per seed in a population). For inputs
that small, torch's fixed cost per operation outweighs the arithmetic, so the loops act in numpy
instead, over *views* of the networks' weights. The torch networks (``ikrl.sac.policies``,
``ikrl.sac.latent_actors``, ``ikrl.sac.stacked``) stay the readable definition of what an actor
computes; this module computes the same thing, and ``tests/test_numpy_acting.py`` checks it
against their torch ``forward`` for every actor type, single and stacked. (Equal up to float32
rounding, not bit for bit: numpy and torch use different kernels. The training loops' numbers are
this module's; a change of its arithmetic changes them.)

* :class:`NumpyPolicy`: a :class:`~ikrl.sac.policies.SquashedGaussian`'s sample and its
  log-density for one input, the noise drawn from a ``np.random.Generator``;
* :class:`NumpyStackedPolicy`: the same for the S policies of a
  :class:`~ikrl.sac.stacked.StackedPolicy`, one input and one given noise vector per seed;
* :class:`NumpyFrozenModel`: the deterministic map ``g(y, s)`` of a ``LatentActor`` (frozen CVAE
  decoder) or ``SuperActor`` (frozen regressor), for one sample or a batch, built by the model kind's
  ``numpy_form`` (``ikrl.latent.kinds``; beside its actor in ``ikrl.sac.latent_actors``);
* :func:`explore`: the single-seed loop's action, for the actors :func:`mirrors` says it mirrors;
* :func:`act_population`: a population's actions (``PopulationAgent.act``'s numbers, in numpy).

The training loops decide whether they act here or in torch (``ikrl.sac.train``: where this module
mirrors the actor; ``ikrl.sac.population``: on the CPU); the networks do not.

Each class is built from a network by ``of(network)``. Its arrays share memory with the network's
parameters, so they see every optimiser step without copying. ``of`` caches the object per network
and builds a new one only when the parameters have moved to new memory (e.g. flattened into one
buffer by ``ikrl.sac.optim.FlatParameters``, or a parameter replaced), which the parameters' data
pointers tell. The cache holds the networks weakly and adds nothing to their state.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar, cast

import numpy as np
import torch
from torch import nn

from ikrl.env import OBS_ANGLES, OBS_END_EFFECTOR
from ikrl.latent.kinds import LATENT_KINDS

if TYPE_CHECKING:
    from ikrl.sac.policies import MLP, Actor, SquashedGaussian
    from ikrl.sac.stacked import PopulationAgent, StackedPolicy

# Per sampled dimension, the constant of squashed_gaussian_log_prob: log(2 pi) / 2 + 2 log 2.
_LOG2 = math.log(2.0)
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)

ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    # in place where numpy can: they are only ever applied to a layer's fresh output
    "relu": lambda x: np.maximum(x, 0.0, out=x),
    "tanh": lambda x: np.tanh(x, out=x),
    "elu": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0.0))),
    "leaky_relu": lambda x: np.where(x > 0, x, 0.01 * x),
}
"""The activations of ``ikrl.sac.policies`` and ``ikrl.latent.models`` (torch's defaults: ELU alpha 1,
leaky ReLU slope 0.01), by the names the configs use."""


def _activation_name(module: nn.Module) -> str:
    """The name in :data:`ACTIVATIONS` of an activation module of ``ikrl.latent.models.mlp``."""
    if type(module) is nn.ReLU:
        return "relu"
    if type(module) is nn.Tanh:
        return "tanh"
    if type(module) is nn.ELU and module.alpha == 1.0:
        return "elu"
    if type(module) is nn.LeakyReLU and module.negative_slope == 0.01:
        return "leaky_relu"
    raise TypeError(f"no numpy form for {module!r}")


class _CachedPerNetwork:
    """``of(network)`` builds an object from ``network``'s weights once per memory location of its
    parameters (see the module docstring)."""

    _cache: ClassVar[weakref.WeakKeyDictionary]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls._cache = weakref.WeakKeyDictionary()

    @classmethod
    def _cached(cls, owner: nn.Module, weights: nn.Module, build: Callable[[], Any]) -> Any:
        key = tuple(p.data_ptr() for p in weights.parameters())
        entry = cls._cache.get(owner)
        if entry is None or entry[0] != key:
            entry = (key, build())
            cls._cache[owner] = entry
        return entry[1]


def _view(parameter: torch.Tensor) -> np.ndarray:
    """A numpy array sharing ``parameter``'s memory (CPU only)."""
    return parameter.detach().numpy()


def _bounded_log_std(raw: np.ndarray, log_std_min: float, log_std_max: float) -> np.ndarray:
    """``SquashedGaussian.mean_and_log_std``'s bound: min + (max - min)(tanh(raw) + 1)/2."""
    half_range = 0.5 * (log_std_max - log_std_min)
    return np.tanh(raw) * half_range + (log_std_min + half_range)


class NumpyMLP:
    """Linear layers ``(weight (out, in), bias (out,))`` with one activation after every hidden one,
    on one input (in,) or a batch (B, in)."""

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray]], activation: str) -> None:
        self.layers = layers
        self.activation = ACTIVATIONS[activation]

    @classmethod
    def from_mlp(cls, net: MLP) -> NumpyMLP:
        """Views of an ``ikrl.sac.policies.MLP``'s weights."""
        return cls([(_view(layer.weight), _view(layer.bias)) for layer in net.linears], net.activation)

    @classmethod
    def from_sequential(cls, net: nn.Sequential) -> NumpyMLP:
        """Views of an ``ikrl.latent.models.mlp``: Linear, activation, ..., Linear, one kind of activation."""
        modules = list(net)
        linears, activations = cast("list[nn.Linear]", modules[0::2]), modules[1::2]  # checked next
        if not all(type(m) is nn.Linear for m in linears) or len(linears) != len(activations) + 1:
            raise TypeError(f"no numpy form for {net!r}: expected Linear layers with an activation between them")
        names = {_activation_name(m) for m in activations}
        if len(names) > 1:
            raise TypeError(f"no numpy form for {net!r}: more than one kind of activation")
        return cls([(_view(m.weight), _view(m.bias)) for m in linears], names.pop() if names else "relu")

    def __call__(self, x: np.ndarray) -> np.ndarray:
        *hidden, (last_weight, last_bias) = self.layers
        if x.ndim == 1:
            for weight, bias in hidden:
                x = self.activation(weight @ x + bias)
            return last_weight @ x + last_bias
        for weight, bias in hidden:
            x = self.activation(x @ weight.T + bias)
        return x @ last_weight.T + last_bias


class NumpyPolicy(_CachedPerNetwork):
    """A ``SquashedGaussian``'s ``forward`` for one input, in numpy, the noise from a numpy generator."""

    def __init__(self, net: NumpyMLP, out_dim: int, log_std_min: float, log_std_max: float) -> None:
        self.net = net
        self.out_dim = out_dim
        self.log_std_min, self.log_std_max = log_std_min, log_std_max

    @classmethod
    def of(cls, policy: SquashedGaussian) -> NumpyPolicy:
        def build() -> NumpyPolicy:
            return cls(NumpyMLP.from_mlp(policy.net), policy.out_dim, policy.log_std_min, policy.log_std_max)

        return cls._cached(policy, policy.net, build)

    def sample(self, x: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, float]:
        """x (in_dim,) -> ``tanh(mean + std * noise)`` (out_dim,) and its log-density, noise ~ N(0, I) from ``rng``."""
        out = self.net(x)
        d = self.out_dim
        log_std = _bounded_log_std(out[d:], self.log_std_min, self.log_std_max)
        noise = rng.standard_normal(d, dtype=np.float32)
        u = out[:d] + np.exp(log_std) * noise
        # the collected form of squashed_gaussian_log_prob
        log_prob = 2.0 * float(np.sum(u + np.logaddexp(0.0, -2.0 * u))) - float(np.sum(log_std + 0.5 * noise * noise))
        return np.tanh(u), log_prob - d * (_HALF_LOG_2PI + 2.0 * _LOG2)


class NumpyStackedPolicy(_CachedPerNetwork):
    """A ``StackedPolicy``'s ``forward`` for one input per seed, in numpy, with the noise given."""

    def __init__(
        self,
        weights: list[np.ndarray],
        biases: list[np.ndarray],
        activation: str,
        out_dim: int,
        log_std_min: float,
        log_std_max: float,
    ) -> None:
        self.weights, self.biases = weights, biases  # (S, in, out) and (S, 1, out) per layer
        self.activation = ACTIVATIONS[activation]
        self.out_dim = out_dim
        self.log_std_min, self.log_std_max = log_std_min, log_std_max

    @classmethod
    def of(cls, policy: StackedPolicy) -> NumpyStackedPolicy:
        def build() -> NumpyStackedPolicy:
            net = policy.net
            return cls(
                [_view(w) for w in net.weights], [_view(b) for b in net.biases], net.activation,
                policy.out_dim, policy.log_std_min, policy.log_std_max,
            )  # fmt: skip

        return cls._cached(policy, policy.net, build)

    def sample(self, x: np.ndarray, noise: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """x (S, in) and noise (S, d) -> samples (S, d) and their log-densities (S,), float64."""
        h = x[:, None, :]
        for w, b in zip(self.weights[:-1], self.biases[:-1]):
            h = self.activation(np.matmul(h, w) + b)
        out = (np.matmul(h, self.weights[-1]) + self.biases[-1])[:, 0, :]
        d = self.out_dim
        log_std = _bounded_log_std(out[:, d:], self.log_std_min, self.log_std_max)
        u = out[:, :d] + np.exp(log_std) * noise
        log_prob = 2.0 * np.sum(u + np.logaddexp(0.0, -2.0 * u), axis=-1) - np.sum(
            log_std + 0.5 * noise * noise, axis=-1
        )
        return np.tanh(u), log_prob.astype(np.float64) - d * (_HALF_LOG_2PI + 2.0 * _LOG2)


class NumpyFrozenModel(_CachedPerNetwork):
    """``env_action`` of a ``LatentActor`` or ``SuperActor``: ``g(y, s) = tanh(model(scale * y, ee, q))``.

    The model's acting network (its kind's ``acting_network``), with its input built as the model builds
    it (its kind's ``numpy_form``), without its post-processor (the actor's tanh instead).
    """

    def __init__(self, net: NumpyMLP, scale: float, model_input: Callable[..., np.ndarray]) -> None:
        self.net = net
        self.scale = np.float32(scale)
        self.model_input = model_input  # (scaled y, ee, q) -> the network's input

    @classmethod
    def of(cls, actor: Actor) -> NumpyFrozenModel | None:
        """The numpy form of ``actor``'s frozen model; None for an actor without one of these models."""
        # the submodule itself, not getattr: for an actor without one that would raise and catch on every step
        model = actor._modules.get("model")
        kind = LATENT_KINDS.get(getattr(model, "kind", ""))  # None: no latent model (a plain actor)
        if kind is None or not isinstance(model, kind.model_class):
            return None
        # keyed by the network it views (not the CVAE's encoder too): the key is read on every step
        viewed = getattr(model, kind.acting_network)
        return cls._cached(actor, viewed, lambda: kind.numpy_form(model, actor.scale))

    def env_action(self, y: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """y (d,) and obs (obs_dim,), or a batch of both ((B, d), (B, obs_dim)) -> joint actions (..., N)."""
        scaled = y.astype(np.float32) * self.scale
        x = self.model_input(scaled, obs[..., OBS_END_EFFECTOR], obs[..., OBS_ANGLES])
        return np.tanh(self.net(x))


def mirrors(actor: Actor) -> bool:
    """Whether :func:`explore` computes what ``actor`` samples: the plain actor ("gaussian"), or an actor
    whose frozen model has a numpy form (``LatentActor``, ``SuperActor``)."""
    return actor.actor_type == "gaussian" or NumpyFrozenModel.of(actor) is not None


def explore(actor: Actor, obs: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """The training loop's action for one observation (obs_dim,): a sample of ``actor``'s policy mapped
    to joint actions (action_dim,) (through its frozen model, if it has one) and the sample's log-density.

    ``actor``: one that :func:`mirrors` (an actor with a ``SquashedGaussian`` ``policy``)."""
    policy = cast("SquashedGaussian", actor.policy)  # an actor that mirrors has one
    y, log_prob = NumpyPolicy.of(policy).sample(obs, rng)
    head = NumpyFrozenModel.of(actor)
    return (y if head is None else head.env_action(y, obs)), log_prob


def act_population(
    agent: PopulationAgent, obs: np.ndarray, noise: np.ndarray, acting: np.ndarray, mean: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """``PopulationAgent.act`` in numpy (on the CPU): one observation per seed (obs (S, o), noise (S, d)) ->
    the joint actions (len(acting), N) of the seeds ``acting`` (indices) and every seed's log-prob of
    its sample (S,); ``mean``: act with tanh(mean), still returning the sample's log-prob."""
    policy = NumpyStackedPolicy.of(agent.policy)
    y, log_prob = policy.sample(obs, noise)
    if mean:
        y, _ = policy.sample(obs, np.zeros_like(noise))
    y = y[acting]
    head = NumpyFrozenModel.of(agent.head)  # the frozen model of a latent actor, in numpy
    if head is not None:
        y = head.env_action(y, obs[acting])
    elif agent.head.actor_type != "gaussian":  # an actor type this module does not mirror maps in torch
        with torch.inference_mode():
            y = agent.head.env_action(torch.from_numpy(y), torch.from_numpy(obs[acting])).numpy()
    return y, log_prob
