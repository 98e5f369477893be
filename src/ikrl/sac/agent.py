"""The SAC update (thesis Alg. 1, eqs. 3.20-3.27), readable top to bottom in ``SACAgent.update``.

One update on a minibatch (s, a, r, s', terminated):

0. Forward-model step (``critic_features="learned"`` only, ``ikrl.sac.critic_features``): the MSE of the
   predicted end effector f(s, a) to the one s' recorded; one Adam step. Steps 1-3 see f after it.
1. TD target (eq. 3.21), no gradient:
   ``y = r + gamma (1 - terminated) (min_j Q_targ_j(s', a') - alpha log pi(a'|s'))``, ``a' ~ pi(.|s')``.
   ``terminated`` (not ``done``): a truncated transition still bootstraps (docs/thesis.md §8.1).
2. Critic loss (eq. 3.20): the mean over both critics of ``mean (Q_j(s, a) - y)^2``; one Adam step.
3. Policy loss (eq. 3.23), with the critics just updated: ``mean(alpha log pi(a~|s) - min_j Q_j(s, a~))``
   for the reparameterised ``a~ ~ pi(.|s)``; gradients flow to the actor's parameters only.
4. Temperature loss (eq. 3.24): ``-mean(alpha (log pi(a~|s) + target_entropy))`` with alpha = exp(log alpha)
   learned (log pi detached); alpha in steps 1 and 3 is the value before this step.
5. Soft target update: ``phi_targ <- (1 - tau) phi_targ + tau phi``.

The actor's weights do not change between steps 1 and 3, so ``a'`` and ``a~`` come from one actor
pass over the stacked (s, s') batch (fewer kernels; the same distribution as two passes).
``update`` returns the step's statistics (``UpdateStats``, Python floats: on the CPU reading a
scalar is cheap); the training loop checks them for non-finite values.
"""

from __future__ import annotations

import copy
import math
from typing import Any, NamedTuple

import torch

from ikrl.sac.buffer import Batch
from ikrl.sac.config import SACConfig
from ikrl.sac.critic_features import LearnedNextEndEffector
from ikrl.sac.optim import FlatAdam, FlatParameters, ScalarAdam
from ikrl.sac.policies import Actor, TwinQ

STATS = ("alpha", "q_value", "td_target", "critic_loss", "log_prob", "actor_loss", "alpha_loss")
"""Per-update statistics, in the order the non-finite guard names them (the likeliest cause first):
alpha after its step, the means over the batch of Q_j(s, a) (both critics) and of y, the critic
loss, the mean log pi(a~|s), the actor and the temperature losses."""


class NonFiniteError(ValueError):
    """A loss, Q value, alpha, reward or action became NaN or infinite; the run cannot go on."""


class UpdateStats(NamedTuple):
    alpha: float
    q_value: float
    td_target: float
    critic_loss: float
    log_prob: float
    actor_loss: float
    alpha_loss: float


def _exp(x: float) -> float:
    """math.exp that overflows to inf (an exploding log alpha must reach the non-finite guard)."""
    try:
        return math.exp(x)
    except OverflowError:
        return math.inf


class SACAgent:
    """The actor, the twin critics and their targets, log alpha, and their optimisers.

    The critics', the targets' and the actor's trainable parameters each live in one flat buffer
    (``ikrl.sac.optim.FlatParameters``), so zeroing gradients, Adam and the soft target update
    are whole-buffer ops; log alpha is a Python float with a scalar Adam. A learned forward model among
    the critics' features (``forward_model``) has a flat buffer and an Adam of its own, and the target critics
    share it with the critics (it is no critic weight, so the soft update does not touch it).
    """

    def __init__(self, actor: Actor, critic: TwinQ, config: SACConfig) -> None:
        if critic.action_dim != actor.action_dim or critic.obs_dim != actor.obs_dim:
            raise ValueError(
                f"critic (obs {critic.obs_dim}, action {critic.action_dim}) does not match "
                f"actor (obs {actor.obs_dim}, action {actor.action_dim})"
            )
        self.config = config
        self.actor = actor
        self.critic = critic
        self.critic_target = copy.deepcopy(critic).requires_grad_(False)
        features = critic.features
        self.forward_model = features if isinstance(features, LearnedNextEndEffector) else None
        if self.forward_model is not None:
            self.critic_target.features = self.forward_model  # the one model, not a frozen copy
        self.log_alpha = math.log(config.init_alpha)
        self.target_entropy = config.resolve_target_entropy(actor.output_dim)
        self.gamma, self.tau = float(config.gamma), float(config.tau)
        self._actor_flat = FlatParameters(p for p in actor.parameters() if p.requires_grad)
        self._critic_flat = FlatParameters(critic.net.parameters())
        self._target_flat = FlatParameters(self.critic_target.net.parameters(), with_grad=False)
        self._actor_params = self._actor_flat.params
        self.critic_optimizer = FlatAdam(self._critic_flat, config.lr_q)
        self.actor_optimizer = FlatAdam(self._actor_flat, config.lr_actor)
        self.alpha_optimizer = ScalarAdam(config.lr_alpha) if config.learn_alpha else None
        self.forward_model_optimizer: FlatAdam | None = None
        if self.forward_model is not None:
            self._forward_model_flat = FlatParameters(self.forward_model.parameters())
            self.forward_model_optimizer = FlatAdam(self._forward_model_flat, config.lr_model)

    @property
    def n_joints(self) -> int:
        return self.actor.action_dim

    @property
    def alpha(self) -> float:
        return _exp(self.log_alpha)

    @torch.no_grad()
    def td_target(
        self,
        reward: torch.Tensor,
        terminated: torch.Tensor,
        next_obs: torch.Tensor,
        next_action: torch.Tensor,
        next_log_prob: torch.Tensor,
        alpha: float,
    ) -> torch.Tensor:
        """Eq. 3.21: ``r + gamma (1 - terminated) (min_j Q_targ_j(s', a') - alpha log pi(a'|s'))``, (B,).

        Only a terminal s' (success) cuts the bootstrap; a transition that ended the episode by
        truncation (the 400-step limit) is stored with terminated = 0 and bootstraps.
        """
        next_q = self.critic_target.min_q(next_obs, next_action)
        return reward + self.gamma * (1.0 - terminated) * (next_q - alpha * next_log_prob)

    def update(self, batch: Batch) -> UpdateStats:
        """One gradient step on critics, actor and alpha, then the soft target update."""
        obs, action, reward, terminated, next_obs = batch
        n = obs.shape[0]
        alpha = _exp(self.log_alpha)

        # 0. Forward-model step (critic_features "learned"): fit f(s, a) to the end effector s' recorded.
        if self.forward_model is not None:
            assert self.forward_model_optimizer is not None  # made with the forward model
            model_loss = self.forward_model.loss(obs, action, next_obs)
            self.forward_model_optimizer.zero_grad()
            model_loss.backward()
            self.forward_model_optimizer.step()

        # One actor pass for s (policy loss, with gradient) and s' (TD target, detached).
        sampled, log_prob = self.actor(torch.cat((obs, next_obs)))
        pi_action, pi_log_prob = sampled[:n], log_prob[:n]
        next_action, next_log_prob = sampled[n:].detach(), log_prob[n:].detach()

        # 1. TD target (eq. 3.21).
        td_target = self.td_target(reward, terminated, next_obs, next_action, next_log_prob, alpha)

        # 2. Critic step (eq. 3.20 for both critics).
        q = self.critic(obs, action)  # (2, B)
        critic_loss = (q - td_target).square().mean()
        self.critic_optimizer.zero_grad()
        critic_loss.backward()
        self.critic_optimizer.step()

        # 3. Policy step (eq. 3.23), through the updated critics; only the actor's gradients are computed.
        actor_loss = (alpha * pi_log_prob - self.critic.min_q(obs, pi_action)).mean()
        self.actor_optimizer.zero_grad()
        actor_loss.backward(inputs=self._actor_params)
        self.actor_optimizer.step()

        # 4. Temperature step (eq. 3.24): L = -alpha (mean log pi + H), alpha = exp(log alpha),
        #    so dL/d(log alpha) = L.
        mean_log_prob = float(pi_log_prob.detach().mean())
        alpha_loss = -alpha * (mean_log_prob + self.target_entropy)
        if self.alpha_optimizer is not None:
            self.log_alpha = self.alpha_optimizer.step(self.log_alpha, alpha_loss)

        # 5. Soft target update.
        self._target_flat.data.lerp_(self._critic_flat.data, self.tau)

        q_value, td_mean, critic_value, actor_value = torch.stack(
            (q.detach().mean(), td_target.mean(), critic_loss.detach(), actor_loss.detach())
        ).tolist()
        return UpdateStats(
            alpha=_exp(self.log_alpha),
            q_value=q_value,
            td_target=td_mean,
            critic_loss=critic_value,
            log_prob=mean_log_prob,
            actor_loss=actor_value,
            alpha_loss=alpha_loss,
        )

    # ------------------------------------------------------------------ state

    def state_dict(self) -> dict[str, Any]:
        """Plain tensors and containers only (``torch.load(weights_only=True)`` reads them)."""
        optimizers = {"critic": self.critic_optimizer.state_dict(), "actor": self.actor_optimizer.state_dict()}
        if self.alpha_optimizer is not None:
            optimizers["alpha"] = self.alpha_optimizer.state_dict()
        if self.forward_model_optimizer is not None:  # the model's weights are in the critic's state dict
            optimizers["forward_model"] = self.forward_model_optimizer.state_dict()
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "log_alpha": float(self.log_alpha),
            "optimizers": optimizers,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.critic_target.load_state_dict(state["critic_target"])
        self.log_alpha = float(state["log_alpha"])
        optimizers = state.get("optimizers", {})
        if "critic" in optimizers:
            self.critic_optimizer.load_state_dict(optimizers["critic"])
        if "actor" in optimizers:
            self.actor_optimizer.load_state_dict(optimizers["actor"])
        if self.alpha_optimizer is not None and "alpha" in optimizers:
            self.alpha_optimizer.load_state_dict(optimizers["alpha"])
        if self.forward_model_optimizer is not None and "forward_model" in optimizers:
            self.forward_model_optimizer.load_state_dict(optimizers["forward_model"])
