"""S independent SAC agents as one batched computation (population training, one agent per seed).

The agents share nothing but the arithmetic: every network of seed s is member s of a stacked
module whose layers are (S, in, out) weights, so a layer of all S policies is one ``baddbmm``,
and the twin critics of all seeds are one ensemble of 2 S members (seed s: members 2s, 2s + 1).
The update is ``ikrl.sac.agent.SACAgent.update`` for every seed at once: each seed's losses are
means over its own minibatch, and the population minimises their sum, so the gradient of seed
s's weights is the gradient of its own loss (the seeds' weights are disjoint). Adam runs per
member with its own step count (``ikrl.sac.optim.MemberAdam``), so a seed that has not started updating
yet (its buffer still below ``start_buffer_size``) or has finished its run is left exactly as it
is while the others step: the ``active`` mask of :meth:`PopulationAgent.update`.

Built from the S single-seed agents and written back into them (``write_back``; ``read_from`` the
other way), so each seed's checkpoint is the single-seed checkpoint. Acting: ``PopulationAgent.act``
in torch; on the CPU the training loop acts with ``ikrl.sac.numpy_acting.act_population``.
"""

from __future__ import annotations

import copy
from typing import cast

import numpy as np
import torch
from torch import nn

from ikrl.sac.agent import SACAgent
from ikrl.sac.buffer import Batch
from ikrl.sac.config import SACConfig
from ikrl.sac.critic_features import LearnedNextEndEffector, NextEndEffector
from ikrl.sac.optim import MemberAdam, VectorScalarAdam
from ikrl.sac.policies import (
    Actor,
    EnsembleMLP,
    SquashedGaussian,
    TanhGaussianHead,
    critic_input,
    squashed_gaussian_log_prob,
)


def _ensemble_like(n: int, in_dim: int, hidden: list[int], out_dim: int, activation: str) -> EnsembleMLP:
    """An EnsembleMLP whose initial weights are overwritten at once: built without touching torch's RNG."""
    with torch.random.fork_rng(devices=[]):
        return EnsembleMLP(n, in_dim, hidden, out_dim, activation)


class StackedPolicy(TanhGaussianHead):
    """S tanh-squashed Gaussian policies (:class:`ikrl.sac.policies.SquashedGaussian`) as one module: their
    ``mean_and_log_std`` and ``mode`` (:class:`~ikrl.sac.policies.TanhGaussianHead`) on an ensemble of S members;
    the noise is given, one seed's each."""

    net: EnsembleMLP

    def __init__(self, policies: list[SquashedGaussian]) -> None:
        super().__init__()
        first = policies[0]
        layers = first.net.linears
        self.n, self.in_dim, self.out_dim = len(policies), first.in_dim, first.out_dim
        self.log_std_min, self.log_std_max = first.log_std_min, first.log_std_max
        for p in policies:
            if (p.in_dim, p.out_dim, p.log_std_min, p.log_std_max, p.net.activation) != (
                self.in_dim, self.out_dim, self.log_std_min, self.log_std_max, first.net.activation
            ):  # fmt: skip
                raise ValueError("a population's policies must all have one shape")
        hidden = [layer.out_features for layer in layers[:-1]]
        self.net = _ensemble_like(self.n, self.in_dim, hidden, 2 * self.out_dim, first.net.activation)
        for s, policy in enumerate(policies):
            self.read_from(s, policy)

    def forward(self, x: torch.Tensor, noise: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """x (S, B, in), noise (S, B, d) -> tanh(mean + std noise) (S, B, d) and its log-density (S, B)."""
        mean, log_std = self.mean_and_log_std(x)
        u = torch.addcmul(mean, log_std.exp(), noise)
        return torch.tanh(u), squashed_gaussian_log_prob(noise, log_std, u)

    def write_back(self, s: int, policy: SquashedGaussian) -> None:
        """Member s's weights into the single policy (an ``nn.Linear`` weight is the transpose)."""
        with torch.no_grad():
            for i, layer in enumerate(policy.net.linears):
                layer.weight.copy_(self.net.weights[i][s].T)
                layer.bias.copy_(self.net.biases[i][s, 0])

    def read_from(self, s: int, policy: SquashedGaussian) -> None:
        """The inverse of :meth:`write_back`: member s takes the single policy's weights."""
        with torch.no_grad():
            for i, layer in enumerate(policy.net.linears):
                self.net.weights[i][s].copy_(layer.weight.T)
                self.net.biases[i][s, 0].copy_(layer.bias)


class StackedNextEndEffector(nn.Module):
    """S learned forward models (:class:`ikrl.sac.critic_features.LearnedNextEndEffector`, one per seed) as one
    module: an ensemble of S members whose layer l of seed s is the single model's, transposed. Obs (S, B, o),
    action (S, B, N); ``forward`` the critics' features (S, B, 4) with the weights detached, ``losses`` each
    seed's MSE (S,). The weights are filled by ``PopulationAgent.read_from``."""

    width = LearnedNextEndEffector.width

    def __init__(self, models: list[LearnedNextEndEffector]) -> None:
        super().__init__()
        first = models[0]
        for model in models:
            if (model.n_joints, model.hidden, model.inputs) != (first.n_joints, first.hidden, first.inputs):
                raise ValueError("a population's forward models must all have one shape")
        self.inputs = first.inputs
        self.net = _ensemble_like(len(models), self.inputs.width(first.n_joints), first.hidden, 2, "relu")

    def move(self, obs: torch.Tensor, action: torch.Tensor, detach_weights: bool = False) -> torch.Tensor:
        x = self.inputs(obs, action)
        weights, biases = list(self.net.weights), list(self.net.biases)
        for i, (w, b) in enumerate(zip(weights, biases)):
            x = torch.baddbmm(b.detach(), x, w.detach()) if detach_weights else torch.baddbmm(b, x, w)
            if i < len(weights) - 1:
                x = torch.relu(x)
        return x

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.inputs.features(obs, self.move(obs, action, detach_weights=True))

    def losses(self, obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
        return (self.move(obs, action) - self.inputs.target(obs, next_obs)).square().mean((1, 2))


def _exp(x: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore"):
        return np.exp(x)  # an exploding log alpha becomes inf and reaches the non-finite guard


class PopulationAgent:
    """The S seeds' policies, twin critics, target critics and log alphas, updated as one.

    ``head`` maps the policies' samples y (..., d) and observations to the N joint actions: the
    identity for the plain actor, the frozen decoder / regressor of a latent actor (one model,
    shared by every seed: a population trains one latent variant on one Table 5.1 model).
    """

    def __init__(
        self,
        agents: list[SACAgent],
        config: SACConfig,
        generators: list[torch.Generator],
        device: torch.device | str = "cpu",
    ) -> None:
        if not agents:
            raise ValueError("a population needs at least one agent")
        self.config = config
        self.n = len(agents)
        self.generators = generators
        self.device = torch.device(device)
        actors = [agent.actor for agent in agents]
        policies = []
        for actor in actors:
            policy = getattr(actor, "policy", None)
            if not isinstance(policy, SquashedGaussian):
                raise TypeError(
                    f"a {type(actor).__name__} has no SquashedGaussian policy; population training needs one"
                )
            policies.append(policy)
        _check_same_frozen_model(actors)
        # The head maps samples to joint actions (a frozen model's forward): seed 0's actor on the CPU, a
        # copy on another device (the single-seed agents, whose state is saved, stay on the CPU).
        self.head = actors[0] if self.device.type == "cpu" else copy.deepcopy(actors[0]).to(self.device)
        self.policy = StackedPolicy(policies).to(self.device)
        critics = [agent.critic for agent in agents]
        first = critics[0].net
        hidden = [int(w.shape[-1]) for w in first.weights[:-1]]
        in_dim = int(first.weights[0].shape[1])
        self.n_critics = critics[0].n_critics
        # What else the critics see (SACConfig.critic_features): the kinematics of one arm, one module for every
        # seed; a learned forward model, one per seed (its weights and Adam state read from each agent below).
        features = critics[0].features
        self.critic_features: StackedNextEndEffector | NextEndEffector | None
        self.forward_model_optimizer: MemberAdam | None = None
        if isinstance(features, LearnedNextEndEffector):
            models = cast("list[LearnedNextEndEffector]", [agent.forward_model for agent in agents])  # one config
            self.critic_features = StackedNextEndEffector(models).to(self.device)
            self._forward_model_params: list[torch.Tensor] = list(self.critic_features.parameters())
            self.forward_model_optimizer = MemberAdam(self._forward_model_params, self.n, config.lr_model)
        else:
            self.critic_features = None if features is None else copy.deepcopy(features).to(self.device)
        self.critic = _ensemble_like(self.n * self.n_critics, in_dim, hidden, 1, first.activation).to(self.device)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.output_dim = self.policy.out_dim
        self.target_entropy = agents[0].target_entropy
        self.gamma, self.tau = float(config.gamma), float(config.tau)
        # A myopic critic (gamma 0) has the reward as its TD target: the update skips s' (the policy's and
        # the target critics' passes over it; 9-28 % of a population's training, benchmarks/bench_myopic_update.py). Tests turn it off to
        # compare with the full computation, which gives the same numbers bit for bit.
        self.skip_next_state = self.gamma == 0.0
        self.log_alpha = np.zeros(self.n)
        self._actor_params: list[torch.Tensor] = list(self.policy.parameters())
        self._critic_params: list[torch.Tensor] = list(self.critic.parameters())
        self._target_params: list[torch.Tensor] = list(self.critic_target.parameters())
        self.actor_optimizer = MemberAdam(self._actor_params, self.n, config.lr_actor)
        self.critic_optimizer = MemberAdam(self._critic_params, self.n * self.n_critics, config.lr_q)
        self.alpha_optimizer = VectorScalarAdam(self.n, config.lr_alpha) if config.learn_alpha else None
        for s, agent in enumerate(agents):  # each seed's critics, targets, log alpha and Adam state
            self.read_from(s, agent)

    @property
    def alpha(self) -> np.ndarray:
        return _exp(self.log_alpha)

    def env_action(self, y: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        return self.head.env_action(y, obs)

    @torch.inference_mode()
    def act(
        self, obs: np.ndarray, noise: np.ndarray, acting: np.ndarray, mean: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """Acting in the env, in torch on the population's device: one observation per seed (obs (S, o),
        noise (S, d), numpy) -> the joint actions (len(acting), N) of the seeds ``acting`` (indices) and
        every seed's log-prob of its sample (S,). ``mean``: act with tanh(mean) (docs/thesis.md §8.2's
        ablation; the sample's log-prob is still returned). On the CPU the training loop acts with
        ``ikrl.sac.numpy_acting.act_population`` instead, the same numbers in numpy."""
        x = torch.from_numpy(obs).to(self.device)[:, None, :]
        sample, log_prob = self.policy(x, torch.from_numpy(noise).to(self.device)[:, None, :])
        y = (self.policy.mode(x) if mean else sample)[:, 0]
        index = torch.from_numpy(np.asarray(acting)).to(self.device)
        actions = self.head.env_action(y[index], x[index, 0])
        return actions.float().cpu().numpy(), log_prob[:, 0].double().cpu().numpy()

    def q_values(self, net: EnsembleMLP, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Both critics of every seed: obs (S, B, o), action (S, B, N) -> (S, n_critics, B)."""
        x = critic_input(obs, action, self.critic_features)
        s, b, width = x.shape
        x = x.unsqueeze(1).expand(s, self.n_critics, b, width).reshape(s * self.n_critics, b, width)
        return net(x).view(s, self.n_critics, b)

    def sample_noise(self, shape: tuple[int, int], active: np.ndarray) -> torch.Tensor:
        """(S, B, d) standard normal noise, seed s's from its own generator; zeros where not active
        (a seed that does not update draws nothing, so its stream is as if it ran alone)."""
        noise = torch.zeros((self.n, *shape))
        for s in np.flatnonzero(active):
            noise[s] = torch.randn(shape, generator=self.generators[s])
        return noise.to(self.device)  # drawn on the CPU: a seed's stream is the same on every device

    def update(self, batch: Batch, active: np.ndarray) -> np.ndarray:
        """One SAC update (``SACAgent.update``) of the seeds where ``active`` is set; (7, S) statistics,
        rows in the order of ``ikrl.sac.agent.STATS``.

        ``batch``: tensors with a leading seed axis (S, B, ...). Rows of inactive seeds are computed
        alongside (their values are ignored) but their weights, moments, targets and alphas stay."""
        obs, action, reward, terminated, next_obs = (t.to(self.device, non_blocking=True) for t in batch)
        n = obs.shape[1]
        all_active = bool(active.all())
        alpha = self.alpha
        alpha_t = torch.from_numpy(alpha.astype(np.float32))[:, None].to(self.device)  # (S, 1)

        # 0. Forward-model step (critic_features "learned"): each seed's MSE, the sum over seeds.
        if self.forward_model_optimizer is not None:
            assert isinstance(self.critic_features, StackedNextEndEffector)  # the optimiser's model
            self.forward_model_optimizer.zero_grad()
            self.critic_features.losses(obs, action, next_obs).sum().backward()
            self.forward_model_optimizer.step(None if all_active else active)

        # One policy pass for s (policy loss) and s' (TD target), as the single agent does; s alone when
        # the critic is myopic. The noise for s' is drawn either way, so a seed's stream does not depend on it.
        skip = self.skip_next_state
        x = obs if skip else torch.cat((obs, next_obs), dim=1)
        noise = self.sample_noise((2 * n, self.output_dim), active)
        y, log_prob = self.policy(x, noise[:, :n] if skip else noise)
        sampled = self.env_action(y, x)
        pi_action, pi_log_prob = sampled[:, :n], log_prob[:, :n]

        # 1. TD target (eq. 3.21); with gamma 0 the reward.
        with torch.no_grad():
            if skip:
                td_target = reward.contiguous()  # the layout of the full path's result: its mean rounds the same
            else:
                next_action, next_log_prob = sampled[:, n:].detach(), log_prob[:, n:].detach()
                next_q = self.q_values(self.critic_target, next_obs, next_action).amin(1)
                td_target = reward + self.gamma * (1.0 - terminated) * (next_q - alpha_t * next_log_prob)

        # 2. Critic step: each seed's loss is the mean over its critics and minibatch; the sum over seeds.
        q = self.q_values(self.critic, obs, action)  # (S, 2, B)
        critic_losses = (q - td_target.unsqueeze(1)).square().mean((1, 2))
        self.critic_optimizer.zero_grad()
        critic_losses.sum().backward()
        self.critic_optimizer.step(None if all_active else np.repeat(active, self.n_critics))

        # 3. Policy step through the updated critics.
        min_q = self.q_values(self.critic, obs, pi_action).amin(1)
        actor_losses = (alpha_t * pi_log_prob - min_q).mean(1)
        self.actor_optimizer.zero_grad()
        actor_losses.sum().backward(inputs=self._actor_params)
        self.actor_optimizer.step(None if all_active else active)

        # 4. Temperature step (eq. 3.24), per seed.
        q_mean, td_mean, critic_value, actor_value, mean_log_prob = torch.stack(
            (q.detach().mean((1, 2)), td_target.mean(1), critic_losses.detach(), actor_losses.detach(),
             pi_log_prob.detach().mean(1))
        ).double().cpu().numpy()  # fmt: skip
        alpha_loss = -alpha * (mean_log_prob + self.target_entropy)
        if self.alpha_optimizer is not None:
            self.log_alpha = self.alpha_optimizer.step(self.log_alpha, alpha_loss, active)

        # 5. Soft target update, only the active seeds' targets.
        with torch.no_grad():
            if all_active:
                torch._foreach_lerp_(self._target_params, self._critic_params, self.tau)
            else:
                weight = torch.from_numpy(np.repeat(active, self.n_critics) * np.float32(self.tau)).to(self.device)
                for target, param in zip(self._target_params, self._critic_params):
                    target.lerp_(param, weight.view(-1, *([1] * (param.dim() - 1))))
        return np.stack((self.alpha, q_mean, td_mean, critic_value, mean_log_prob, actor_value, alpha_loss))

    # ------------------------------------------------------------------ to and from single agents

    def write_back(self, s: int, agent: SACAgent) -> None:
        """Put seed s's weights, targets, log alpha and optimiser states (and forward model) into the single-seed
        ``agent``."""
        self._exchange(s, agent, to_agent=True)

    def read_from(self, s: int, agent: SACAgent) -> None:
        """The inverse of :meth:`write_back`: seed s takes the single agent's state (a resumed run)."""
        self._exchange(s, agent, to_agent=False)

    @torch.no_grad()
    def _exchange(self, s: int, agent: SACAgent, to_agent: bool) -> None:
        critics = list(range(s * self.n_critics, (s + 1) * self.n_critics))
        policy = cast(SquashedGaussian, agent.actor.policy)  # __init__ checked each actor has one
        pairs: list[tuple[list[torch.Tensor], list[torch.Tensor]]] = [  # (views of the stacked ones, the single ones)
            (single_views(self._actor_params, [s], "policy"), list(policy.parameters())),
            (single_views(self._critic_params, critics, "critic"), list(agent.critic.net.parameters())),
            (single_views(self._target_params, critics, "critic"), list(agent.critic_target.net.parameters())),
        ]
        optimizers = [(self.actor_optimizer, agent.actor_optimizer, [s], "policy"),
                      (self.critic_optimizer, agent.critic_optimizer, critics, "critic")]  # fmt: skip
        if self.forward_model_optimizer is not None:  # the model's layers are laid out as the policy's
            model, model_optimizer = agent.forward_model, agent.forward_model_optimizer
            assert model is not None and model_optimizer is not None  # one config: every seed's agent has a model
            pairs.append((single_views(self._forward_model_params, [s], "policy"), list(model.parameters())))
            optimizers.append((self.forward_model_optimizer, model_optimizer, [s], "policy"))
        for stacked_adam, single_adam, members, kind in optimizers:
            shapes = single_views(stacked_adam.params, members, kind)
            pairs.append((single_views(stacked_adam.exp_avg, members, kind), split_flat(single_adam.exp_avg, shapes)))
            pairs.append(
                (single_views(stacked_adam.exp_avg_sq, members, kind), split_flat(single_adam.exp_avg_sq, shapes))
            )
            if to_agent:
                single_adam.step_count = int(stacked_adam.steps[members[0]])
            else:
                stacked_adam.steps[members] = float(single_adam.step_count)
        for stacked_tensors, single_tensors in pairs:
            for stacked, single in zip(stacked_tensors, single_tensors, strict=True):
                (single if to_agent else stacked).copy_(stacked if to_agent else single)
        alpha, single_alpha = self.alpha_optimizer, agent.alpha_optimizer
        if to_agent:
            agent.log_alpha = float(self.log_alpha[s])
            if alpha is not None and single_alpha is not None:
                single_alpha.step_count = int(alpha.step_count[s])
                single_alpha.exp_avg, single_alpha.exp_avg_sq = float(alpha.exp_avg[s]), float(alpha.exp_avg_sq[s])
        else:
            self.log_alpha[s] = agent.log_alpha
            if alpha is not None and single_alpha is not None:
                alpha.step_count[s], alpha.exp_avg[s] = single_alpha.step_count, single_alpha.exp_avg
                alpha.exp_avg_sq[s] = single_alpha.exp_avg_sq


def single_views(tensors: list[torch.Tensor], members: list[int], kind: str) -> list[torch.Tensor]:
    """Views of stacked tensors (an ensemble's weights..., biases...) as the single network's
    parameters of ``members``, in the order of its flat optimiser buffer. "policy": one member, the
    MLP's (weight (out, in), bias) per layer; "critic": the member pair of one seed, the twin
    ensemble's weights then biases."""
    n_layers = len(tensors) // 2
    weights, biases = tensors[:n_layers], tensors[n_layers:]
    if kind == "policy":
        (s,) = members
        return [t for w, b in zip(weights, biases) for t in (w[s].T, b[s, 0])]
    rows = slice(members[0], members[-1] + 1)
    return [w[rows] for w in weights] + [b[rows] for b in biases]


def split_flat(flat: torch.Tensor, shapes: list[torch.Tensor]) -> list[torch.Tensor]:
    """Views of a flat buffer as consecutive tensors of the shapes of ``shapes``, which must fill it."""
    views, offset = [], 0
    for like in shapes:
        views.append(flat[offset : offset + like.numel()].view(like.shape))
        offset += like.numel()
    if offset != flat.numel():
        raise ValueError(f"the population's optimiser holds {offset} moments per seed, the agent's {flat.numel()}")
    return views


def _check_same_frozen_model(actors: list[Actor]) -> None:
    """The seeds of a population act through one frozen model (shared); refuse different ones."""
    models: list[nn.Module | None] = [getattr(actor, "model", None) for actor in actors]
    if models[0] is None:
        return
    reference = models[0].state_dict()
    for s, model in enumerate(models[1:], start=1):
        assert model is not None  # the seeds' actors are of one type
        state = model.state_dict()
        if state.keys() != reference.keys() or any(not torch.equal(state[k], reference[k]) for k in reference):
            raise ValueError(
                f"seed #{s} of the population acts through another frozen model than seed #0; they must share one"
            )
