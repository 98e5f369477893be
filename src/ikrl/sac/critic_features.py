"""What the critics may see besides (s, a): the end effector the action puts the arm at.

``SACConfig.critic_features = "kinematic"`` (not in the thesis; off by default) appends to each critic's
input concat(s, a) the end effector after the action, ee' = FK(q + a), and its offset to the target,
ee' - target: four numbers computed, differentiably, by the arm's own forward kinematics
(``ikrl.kinematics.forward_kinematics``, the environment's action map ``ikrl.env.angles_after``).

``"learned"`` appends the same four numbers with ee' predicted by a forward model f(s, a) instead
(:class:`LearnedNextEndEffector`, a ReLU MLP of ``SACConfig.model_hidden``), which the agent learns from its own
replay data: one Adam step (``SACConfig.lr_model``) per update on the MSE to the end effector each transition
recorded in s', on the update's minibatch, before the critics' step. What f sees (``SACConfig.model_input``):
"action", the pose (end effector, cos and sin of the angles) and the action, f predicting the end effector's move;
or "next_angles", cos and sin of the angles after the action (the environment's action map, as the kinematic
features apply it), f predicting the end effector there. The angles are absolute, so the end effector is a
linear function of the second input, with the link lengths as weights: f has to learn the lengths, not the
trigonometry, and every state it has visited is an example of the same function. The critics and the actor see f's output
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

import dataclasses
import itertools
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, cast

import torch
import torch.nn.functional as F
from torch import nn

from ikrl.env import ACTION_MODES, OBS_ANGLES, OBS_END_EFFECTOR, OBS_TARGET, PlanarArmConfig, angles_after
from ikrl.kinematics import forward_kinematics
from ikrl.sac.config import CRITIC_FEATURES, MODEL_INPUTS
from ikrl.validation import require_choice


@dataclass(frozen=True)
class ActionMap:
    """How the environment turns an action into the next joint angles (``ikrl.env.angles_after``): its six
    action settings, for a module that maps actions as the environment does."""

    action_mode: str = "strategic"
    rescale_actions: bool = False
    action_min: float = -1.0
    action_max: float = 1.0
    action_low: float = -1.0
    action_high: float = 1.0

    def __post_init__(self) -> None:
        require_choice("action_mode", self.action_mode, ACTION_MODES)
        object.__setattr__(self, "rescale_actions", bool(self.rescale_actions))
        for name in ("action_min", "action_max", "action_low", "action_high"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @classmethod
    def of_env(cls, env_config: PlanarArmConfig) -> ActionMap:
        return cls(
            env_config.action_mode,
            env_config.rescale_actions,
            env_config.action_min,
            env_config.action_max,
            float(env_config.action_low[0]),  # the same bound for every joint
            float(env_config.action_high[0]),
        )

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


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
        self.action_map = ActionMap(action_mode, rescale_actions, action_min, action_max, action_low, action_high)
        self.register_buffer("lengths", torch.tensor([float(x) for x in lengths], dtype=torch.float32))

    @classmethod
    def of_env(cls, env_config: PlanarArmConfig) -> NextEndEffector:
        return cls([float(x) for x in env_config.lengths], **ActionMap.of_env(env_config).to_dict())

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        ee = forward_kinematics(angles_after(obs[..., OBS_ANGLES], action, self.action_map), self.lengths)
        return torch.cat((ee, ee - obs[..., OBS_TARGET]), dim=-1)

    def to_dict(self) -> dict[str, Any]:
        """Plain values for a checkpoint (``weights_only``-safe); ``from_dict`` rebuilds it."""
        return {"kind": "kinematic", "lengths": [float(x) for x in self.lengths.tolist()], **self.action_map.to_dict()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> NextEndEffector:
        return cls(**_settings_of("kinematic", data))


@dataclass(frozen=True)
class ModelInput:
    """What a forward model sees and predicts (``SACConfig.model_input``); the reach is the unit of positions.

    "action": the end effector / reach, cos and sin of the joint angles (the observation's angles wrap at 2 pi;
    their cos and sin do not) and the action, (..., 2 + 3 N); the output is the end effector's move / reach.
    "next_angles": cos and sin of the angles after the action (``action_map``, the environment's), (..., 2 N);
    the output is the end effector there / reach. Neither sees the target: it does not move the arm, and
    relabelling changes it."""

    kind: str
    reach: float
    action_map: ActionMap | None = None  # "next_angles" only

    def __post_init__(self) -> None:
        require_choice("SACConfig.model_input", self.kind, MODEL_INPUTS)
        if (self.kind == "next_angles") != (self.action_map is not None):
            raise ValueError("a forward model on the next angles needs the environment's action map, and only it")

    def width(self, n_joints: int) -> int:
        return 2 * n_joints if self.kind == "next_angles" else 2 + 3 * n_joints

    def __call__(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        angles = obs[..., OBS_ANGLES]
        if self.action_map is not None:
            after = angles_after(angles, action, self.action_map)
            return torch.cat((after.cos(), after.sin()), dim=-1)
        return torch.cat((obs[..., OBS_END_EFFECTOR] / self.reach, angles.cos(), angles.sin(), action), dim=-1)

    def target(self, obs: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
        """What the model is fitted to, (..., 2), from the end effectors the transition recorded."""
        if self.kind == "next_angles":
            return next_obs[..., OBS_END_EFFECTOR] / self.reach
        return (next_obs[..., OBS_END_EFFECTOR] - obs[..., OBS_END_EFFECTOR]) / self.reach

    def features(self, obs: torch.Tensor, output: torch.Tensor) -> torch.Tensor:
        """The critics' four features from the model's output (..., 2): the end effector after the action, and
        its offset to the target."""
        ee = self.reach * output if self.kind == "next_angles" else obs[..., OBS_END_EFFECTOR] + self.reach * output
        return torch.cat((ee, ee - obs[..., OBS_TARGET]), dim=-1)


class LearnedNextEndEffector(nn.Module):
    """(obs (..., 4 + N), action (..., N)) -> (..., 4): ee' = f(obs, action) predicted, and ee' - target.

    f is an MLP (``inputs`` -> ``hidden`` ReLU -> 2; :class:`ModelInput`: what it sees and predicts, in units of
    the arm's reach). ``forward`` is what the critics see: f with its weights detached, so only
    the input (the action) carries a gradient. ``loss`` is f's own objective, the MSE on a minibatch,
    with the gradient to its weights. The population's counterpart, one f per seed, is
    ``ikrl.sac.stacked.StackedNextEndEffector``.
    """

    width = 4

    def __init__(
        self,
        n_joints: int,
        hidden: tuple[int, ...] | list[int] = (128, 128),
        reach: float = 1.0,
        model_input: str = "action",
        action_map: ActionMap | dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        self.n_joints, self.hidden, self.reach = int(n_joints), [int(h) for h in hidden], float(reach)
        if isinstance(action_map, dict):
            action_map = ActionMap(**action_map)
        self.inputs = ModelInput(model_input, self.reach, action_map)
        sizes = [self.inputs.width(self.n_joints), *self.hidden, 2]
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in itertools.pairwise(sizes))

    def move(self, obs: torch.Tensor, action: torch.Tensor, detach_weights: bool = False) -> torch.Tensor:
        """f's output (..., 2): the end effector's move, or its position after the action, / reach."""
        x = self.inputs(obs, action)
        for i, layer in enumerate(cast("Iterable[nn.Linear]", self.layers)):
            weight, bias = (
                (layer.weight.detach(), layer.bias.detach()) if detach_weights else (layer.weight, layer.bias)
            )
            x = F.linear(x, weight, bias)
            if i < len(self.layers) - 1:
                x = F.relu(x)
        return x

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.inputs.features(obs, self.move(obs, action, detach_weights=True))

    def loss(self, obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
        """f's MSE on a minibatch: its output against what each transition recorded (a scalar)."""
        return (self.move(obs, action) - self.inputs.target(obs, next_obs)).square().mean()

    def to_dict(self) -> dict[str, Any]:
        """Plain values for a checkpoint (its weights travel in the critic's state dict); files written before
        ``model_input`` existed have the "action" input."""
        data = {"kind": "learned", "n_joints": self.n_joints, "hidden": list(self.hidden), "reach": self.reach}
        if self.inputs.action_map is not None:
            data |= {"model_input": self.inputs.kind, "action_map": self.inputs.action_map.to_dict()}
        return data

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
    kind: str,
    env_config: PlanarArmConfig | None,
    model_hidden: tuple[int, ...] | list[int] = (128, 128),
    model_input: str = "action",
) -> NextEndEffector | LearnedNextEndEffector | None:
    """The module behind ``SACConfig.critic_features``: None for "none"; "kinematic" and "learned" need the arm's
    config (its lengths; the learned model's reach and N, and its action map for the "next_angles" input);
    ``model_hidden`` and ``model_input``: the learned model's hidden sizes and input."""
    if kind == "none":
        return None
    if kind not in FEATURE_CLASSES:
        raise ValueError(f"SACConfig.critic_features must be one of {CRITIC_FEATURES}, got {kind!r}")
    if env_config is None:
        raise ValueError(f"SACConfig.critic_features {kind!r} needs the environment's config (the arm's lengths)")
    if kind == "learned":
        action_map = ActionMap.of_env(env_config) if model_input == "next_angles" else None
        return LearnedNextEndEffector(
            env_config.n_joints, model_hidden, float(sum(env_config.lengths)), model_input, action_map
        )
    return NextEndEffector.of_env(env_config)
