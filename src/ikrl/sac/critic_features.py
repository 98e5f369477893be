"""What the critics may see besides (s, a): the end effector the action puts the arm at.

``SACConfig.critic_features = "kinematic"`` (not in the thesis; off by default) appends to each critic's
input concat(s, a) the end effector after the action, ee' = FK(q + a), and its offset to the target,
ee' - target: four numbers computed, differentiably, by the arm's own forward kinematics
(``ikrl.kinematics.forward_kinematics``, the environment's action map ``ikrl.env.angles_after``).

Why (docs/findings.md, "Why N = 20 stays at half the grid"): eq. 4.2's reward is a function of ee' and the target
alone, so a critic on raw (s, a) has to learn the forward kinematics of N joints from the actions it has
seen; at N = 20 it is right near the policy's own actions and undervalues the ones that reach the far
targets. With ee' in its input a gamma-0 critic only has to learn a function of four numbers, and the
actor's gradient reaches the joints through the kinematics. It is model knowledge the thesis's agent did
not have, and the actor is unchanged: the policy still sees only the observation.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from ikrl.env import ACTION_MODES, OBS_ANGLES, OBS_TARGET, PlanarArmConfig, angles_after
from ikrl.kinematics import forward_kinematics
from ikrl.sac.config import CRITIC_FEATURES
from ikrl.validation import require_choice


class NextEndEffector(nn.Module):
    """(obs (..., 4 + N), action (..., N)) -> (..., 4): ee' = FK(q + a) and ee' - target.

    The action is mapped by the environment's own map (``ikrl.env.angles_after``, with this module's six action
    attributes): clipped to [action_low, action_high], rescaled to [action_min, action_max] if
    ``rescale_actions``, added to q ("strategic") or taken as the angles ("one_shot"); without the environment's
    wrap to [0, 2 pi), since FK is periodic.
    """

    width = 4  # ee' (x, y) and ee' - target (x, y)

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
        data = dict(data)
        kind = data.pop("kind", None)
        if kind != "kinematic":
            raise ValueError(f"critic features of kind {kind!r}; known: 'kinematic'")
        return cls(**data)


def critic_features(kind: str, env_config: PlanarArmConfig | None) -> NextEndEffector | None:
    """The module behind ``SACConfig.critic_features``: None for "none"; "kinematic" needs the arm's config."""
    if kind == "none":
        return None
    if kind != "kinematic":
        raise ValueError(f"SACConfig.critic_features must be one of {CRITIC_FEATURES}, got {kind!r}")
    if env_config is None:
        raise ValueError("SACConfig.critic_features 'kinematic' needs the environment's config (the arm's lengths)")
    return NextEndEffector.of_env(env_config)
