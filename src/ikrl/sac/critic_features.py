"""What the critics may see besides (s, a): the end effector the action puts the arm at.

``SACConfig.critic_features = "kinematic"`` (not in the thesis; off by default) appends to each critic's
input concat(s, a) the end effector after the action, ee' = FK(q + a), and its offset to the target,
ee' - target: four numbers computed, differentiably, by the arm's own forward kinematics
(``ikrl.kinematics.forward_kinematics``, the environment's action map ``ikrl.env.angles_after``).

``"learned"`` appends the same four numbers with ee' predicted by a forward model f(s, a) instead
(:class:`LearnedNextEndEffector`, a ReLU MLP of ``SACConfig.model_hidden``), which the agent learns from its own
replay data: one Adam step (``SACConfig.lr_model``) per update on the MSE to the end effector each transition
recorded in s', on the update's minibatch, before the critics' step. The critics and the actor see f's output
as it is: its weights are detached there, so the critic and actor losses never move them, while the actor's
gradient flows through f into the action as it flows through FK in the kinematic case. The target critics
see the same f. No arm knowledge goes in but its reach, the unit f's positions are scaled by.

Why (docs/findings.md, "Why N = 20 stays at half the grid"): eq. 4.2's reward is a function of ee' and the target
alone, so a critic on raw (s, a) has to learn the forward kinematics of N joints from the actions it has
seen; at N = 20 it is right near the policy's own actions and undervalues the ones that reach the far
targets. With ee' in its input a gamma-0 critic only has to learn a function of four numbers, and the
actor's gradient reaches the joints through the kinematics. It is model knowledge the thesis's agent did
not have, and the actor is unchanged: the policy still sees only the observation.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from typing import Any, cast

import torch
import torch.nn.functional as F
from torch import nn

from ikrl.env import ACTION_MODES, OBS_ANGLES, OBS_END_EFFECTOR, OBS_TARGET, PlanarArmConfig, angles_after
from ikrl.kinematics import forward_kinematics
from ikrl.sac.config import CRITIC_FEATURES
from ikrl.validation import require_choice


def _settings_of(kind: str, data: dict[str, Any]) -> dict[str, Any]:
    """A features module's ``to_dict`` without its ``kind``, which must be ``kind``."""
    settings = dict(data)
    found = settings.pop("kind", None)
    if found != kind:
        raise ValueError(f"critic features of kind {found!r}; known: {kind!r}")
    return settings


class NextEndEffector(nn.Module):
    """(obs (..., 4 + N), action (..., N)) -> (..., 4): ee' = FK(q + a) and ee' - target.

    The action is mapped by the environment's own map (``ikrl.env.angles_after``, with this module's six action
    attributes): clipped to [action_low, action_high], rescaled to [action_min, action_max] if
    ``rescale_actions``, added to q ("strategic") or taken as the angles ("one_shot"); without the environment's
    wrap to [0, 2 pi), since FK is periodic.
    """

    width = 4  # ee' (x, y) and ee' - target (x, y)
    lengths: torch.Tensor  # a buffer (registered in __init__)

    def __init__(
        self,
        lengths: list[float],
        action_mode: str = "strategic",
        rescale_actions: bool = False,
        action_min: float = -1.0,
        action_max: float = 1.0,
        action_low: float = -1.0,
        action_high: float = 1.0,
    ) -> None:
        super().__init__()
        self.action_mode = require_choice("action_mode", action_mode, ACTION_MODES)
        self.rescale_actions = bool(rescale_actions)
        self.action_min, self.action_max = float(action_min), float(action_max)
        self.action_low, self.action_high = float(action_low), float(action_high)
        self.register_buffer("lengths", torch.tensor([float(x) for x in lengths], dtype=torch.float32))

    @classmethod
    def of_env(cls, env_config: PlanarArmConfig) -> NextEndEffector:
        return cls(
            [float(x) for x in env_config.lengths],
            env_config.action_mode,
            env_config.rescale_actions,
            env_config.action_min,
            env_config.action_max,
            float(env_config.action_low[0]),  # the same bound for every joint
            float(env_config.action_high[0]),
        )

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        ee = forward_kinematics(angles_after(obs[..., OBS_ANGLES], action, self), self.lengths)
        return torch.cat((ee, ee - obs[..., OBS_TARGET]), dim=-1)

    def to_dict(self) -> dict[str, Any]:
        """Plain values for a checkpoint (``weights_only``-safe); ``from_dict`` rebuilds it."""
        return {
            "kind": "kinematic",
            "lengths": [float(x) for x in self.lengths.tolist()],
            "action_mode": self.action_mode,
            "rescale_actions": self.rescale_actions,
            "action_min": self.action_min,
            "action_max": self.action_max,
            "action_low": self.action_low,
            "action_high": self.action_high,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> NextEndEffector:
        return cls(**_settings_of("kinematic", data))


def model_input(obs: torch.Tensor, action: torch.Tensor, reach: float) -> torch.Tensor:
    """What the forward model sees, (..., 2 + 3 N): the end effector in units of the reach, cos and sin of the
    joint angles (the observation's angles wrap at 2 pi; their cos and sin do not), the action. Not the target:
    it does not move the arm, and relabelling changes it."""
    angles = obs[..., OBS_ANGLES]
    return torch.cat((obs[..., OBS_END_EFFECTOR] / reach, angles.cos(), angles.sin(), action), dim=-1)


def model_target(obs: torch.Tensor, next_obs: torch.Tensor, reach: float) -> torch.Tensor:
    """What the forward model is fitted to, (..., 2): the end effector's move the transition recorded, ee' - ee,
    in units of the reach."""
    return (next_obs[..., OBS_END_EFFECTOR] - obs[..., OBS_END_EFFECTOR]) / reach


def predicted_features(obs: torch.Tensor, move: torch.Tensor, reach: float) -> torch.Tensor:
    """The critics' four features from the model's predicted move (..., 2): ee' = ee + reach * move, ee' - target."""
    ee = obs[..., OBS_END_EFFECTOR] + reach * move
    return torch.cat((ee, ee - obs[..., OBS_TARGET]), dim=-1)


class LearnedNextEndEffector(nn.Module):
    """(obs (..., 4 + N), action (..., N)) -> (..., 4): ee' = f(obs, action) predicted, and ee' - target.

    f is an MLP (``model_input`` -> ``hidden`` ReLU -> 2) predicting the end effector's move in units of the
    arm's reach (``model_target``). ``forward`` is what the critics see: f with its weights detached, so only
    the input (the action) carries a gradient. ``loss`` is f's own objective, the MSE on a minibatch,
    with the gradient to its weights. The population's counterpart, one f per seed, is
    ``ikrl.sac.stacked.StackedNextEndEffector``.
    """

    width = 4

    def __init__(self, n_joints: int, hidden: tuple[int, ...] | list[int] = (128, 128), reach: float = 1.0) -> None:
        super().__init__()
        self.n_joints, self.hidden, self.reach = int(n_joints), [int(h) for h in hidden], float(reach)
        sizes = [2 + 3 * self.n_joints, *self.hidden, 2]
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in itertools.pairwise(sizes))

    def move(self, obs: torch.Tensor, action: torch.Tensor, detach_weights: bool = False) -> torch.Tensor:
        """f's predicted move of the end effector (..., 2), in units of the reach."""
        x = model_input(obs, action, self.reach)
        for i, layer in enumerate(cast("Iterable[nn.Linear]", self.layers)):
            weight, bias = (
                (layer.weight.detach(), layer.bias.detach()) if detach_weights else (layer.weight, layer.bias)
            )
            x = F.linear(x, weight, bias)
            if i < len(self.layers) - 1:
                x = F.relu(x)
        return x

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return predicted_features(obs, self.move(obs, action, detach_weights=True), self.reach)

    def loss(self, obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
        """f's MSE on a minibatch: its predicted move against the one each transition recorded (a scalar)."""
        return (self.move(obs, action) - model_target(obs, next_obs, self.reach)).square().mean()

    def to_dict(self) -> dict[str, Any]:
        """Plain values for a checkpoint (its weights travel in the critic's state dict)."""
        return {"kind": "learned", "n_joints": self.n_joints, "hidden": list(self.hidden), "reach": self.reach}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LearnedNextEndEffector:
        return cls(**_settings_of("learned", data))


CriticFeatures = NextEndEffector | LearnedNextEndEffector
"""Either kind of the critics' features module (``SACConfig.critic_features`` other than "none")."""

FEATURE_CLASSES: dict[str, type[NextEndEffector] | type[LearnedNextEndEffector]] = {
    "kinematic": NextEndEffector,
    "learned": LearnedNextEndEffector,
}


def features_from_dict(data: dict[str, Any]) -> NextEndEffector | LearnedNextEndEffector:
    """The features a checkpoint's ``to_dict()`` describes (either kind)."""
    kind = data.get("kind")
    if kind not in FEATURE_CLASSES:
        raise ValueError(f"critic features of kind {kind!r}; known: {sorted(FEATURE_CLASSES)}")
    return FEATURE_CLASSES[kind].from_dict(data)


def critic_features(
    kind: str, env_config: PlanarArmConfig | None, model_hidden: tuple[int, ...] | list[int] = (128, 128)
) -> NextEndEffector | LearnedNextEndEffector | None:
    """The module behind ``SACConfig.critic_features``: None for "none"; "kinematic" and "learned" need the arm's
    config (its lengths; the learned model's reach and N); ``model_hidden``: the learned model's hidden sizes."""
    if kind == "none":
        return None
    if kind not in FEATURE_CLASSES:
        raise ValueError(f"SACConfig.critic_features must be one of {CRITIC_FEATURES}, got {kind!r}")
    if env_config is None:
        raise ValueError(f"SACConfig.critic_features {kind!r} needs the environment's config (the arm's lengths)")
    if kind == "learned":
        return LearnedNextEndEffector(env_config.n_joints, model_hidden, float(sum(env_config.lengths)))
    return NextEndEffector.of_env(env_config)
