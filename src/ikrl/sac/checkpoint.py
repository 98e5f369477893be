"""SAC checkpoints: plain tensors + metadata, readable with ``torch.load(path, weights_only=True)``.

Layout (a dict; every value a tensor, str, int, float, bool, None, list or dict)::

    format           "ikrl.sac"            format_version  1
    ikrl_version     ikrl.__version__      torch_version   torch.__version__
    actor_type       e.g. "gaussian"       actor_kwargs    what rebuilds the actor (Actor.init_kwargs)
    n_joints, obs_dim, action_dim, output_dim, target_entropy
    critic           {obs_dim, action_dim, hidden, activation, n_critics, features: None or
                     NextEndEffector.to_dict() / LearnedNextEndEffector.to_dict() (SACConfig.critic_features
                     "kinematic" / "learned"; absent in older files)}
    config           SACConfig.to_dict()
    seed, episodes_trained, env_steps, updates, env_kwargs
    state            {actor, critic, critic_target: state dicts (a learned forward model's weights in both, as
                     features.*); log_alpha; optimizers: Adam state dicts (the forward model's as "forward_model")}

Writing goes through ``ikrl.io.atomic_output`` (a killed job leaves no complete-looking file).
Reading refuses, with a ValueError naming the file: an unreadable or truncated file, a file that
is not an ikrl SAC checkpoint, a state with a NaN or infinite tensor (named: a diverged run), and --
when asked -- another N or another actor type.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

import ikrl
from ikrl.io import atomic_output, first_non_finite, load_weights_only
from ikrl.sac.agent import SACAgent
from ikrl.sac.config import SACConfig
from ikrl.sac.critic_features import features_from_dict
from ikrl.sac.policies import ACTOR_TYPES, Actor, DeterministicPolicy, TwinQ

FORMAT = "ikrl.sac"
FORMAT_VERSION = 1
_REQUIRED = (
    "format", "format_version", "actor_type", "actor_kwargs", "n_joints", "obs_dim", "action_dim",
    "critic", "config", "state",
)  # fmt: skip


def plain_data(value: Any, where: str) -> Any:
    """``value`` with numpy scalars/arrays turned into Python values; TypeError for anything exotic."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [plain_data(v, where) for v in value]
    if isinstance(value, dict):
        return {str(k): plain_data(v, where) for k, v in value.items()}
    raise TypeError(f"{where} holds a {type(value).__name__}, which a weights_only checkpoint cannot store")


def checkpoint_dict(
    agent: SACAgent,
    *,
    seed: int,
    episodes_trained: int,
    env_steps: int | None = None,
    updates: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    variant: str | None = None,
) -> dict[str, Any]:
    """The checkpoint as a dict (what ``save_checkpoint`` writes); ``variant``: the ``ikrl.variants``
    name it was trained as (None outside the registry)."""
    actor, critic = agent.actor, agent.critic
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "ikrl_version": ikrl.__version__,
        "torch_version": str(torch.__version__),  # TorchVersion is not weights_only-loadable
        "actor_type": actor.actor_type,
        "actor_kwargs": plain_data(actor.init_kwargs(), "actor_kwargs"),
        "n_joints": int(actor.action_dim),
        "obs_dim": int(actor.obs_dim),
        "action_dim": int(actor.action_dim),
        "output_dim": int(actor.output_dim),
        "target_entropy": float(agent.target_entropy),
        "critic": {
            "obs_dim": critic.obs_dim,
            "action_dim": critic.action_dim,
            "hidden": [int(w.shape[-1]) for w in critic.net.weights[:-1]],
            "activation": critic.net.activation,
            "n_critics": critic.n_critics,
            "features": None if critic.features is None else critic.features.to_dict(),
        },
        "config": agent.config.to_dict(),
        "seed": int(seed),
        "episodes_trained": int(episodes_trained),
        "env_steps": None if env_steps is None else int(env_steps),
        "updates": None if updates is None else int(updates),
        "env_kwargs": plain_data(dict(env_kwargs or {}), "env_kwargs"),
        "variant": variant,
        "state": agent.state_dict(),
    }


def save_checkpoint(
    path: str | os.PathLike,
    agent: SACAgent,
    *,
    seed: int,
    episodes_trained: int,
    env_steps: int | None = None,
    updates: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    variant: str | None = None,
) -> Path:
    """Write ``agent`` (actor, critics, targets, log alpha, optimiser states) and its provenance atomically."""
    data = checkpoint_dict(
        agent, seed=seed, episodes_trained=episodes_trained, env_steps=env_steps, updates=updates, env_kwargs=env_kwargs,
        variant=variant,
    )  # fmt: skip
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as handle:  # to a path, torch names the archive's records after the temporary file
            torch.save(data, handle)
    return Path(path)


@dataclass
class Checkpoint:
    """A loaded checkpoint: the rebuilt agent and the metadata it was saved with."""

    path: Path
    agent: SACAgent
    metadata: dict[str, Any]  # everything but "state"

    @property
    def actor(self) -> Actor:
        return self.agent.actor

    @property
    def config(self) -> SACConfig:
        return self.agent.config

    @property
    def n_joints(self) -> int:
        return int(self.metadata["n_joints"])

    @property
    def actor_type(self) -> str:
        return str(self.metadata["actor_type"])


def _read(path: Path) -> dict[str, Any]:
    data = load_weights_only(path, "checkpoint")  # ValueError naming the file: corrupt, truncated, pickled code
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path} is not an ikrl SAC checkpoint (no format {FORMAT!r} marker)")
    missing = [key for key in _REQUIRED if key not in data]
    if missing:
        raise ValueError(f"checkpoint {path} lacks the keys {missing}")
    if data["format_version"] != FORMAT_VERSION:
        raise ValueError(
            f"checkpoint {path} has format version {data['format_version']}, this ikrl reads {FORMAT_VERSION}"
        )
    if (bad := first_non_finite(data["state"], "state")) is not None:
        raise ValueError(f"checkpoint {path} holds non-finite weights: {bad}; did its training diverge?")
    return data


def load_checkpoint(
    path: str | os.PathLike,
    expected_n_joints: int | None = None,
    expected_actor: str | None = None,
    *,
    expected_variant: str | None = None,
    expected_segment_length: float | None = None,
) -> Checkpoint:
    """Rebuild the agent saved at ``path``; refuse a checkpoint of another N, actor type, variant
    (when the checkpoint records one) or arm (segment length of its training env)."""
    path = Path(path)
    data = _read(path)
    n_joints, actor_type = int(data["n_joints"]), str(data["actor_type"])
    variant = data.get("variant")
    if expected_variant is not None and variant is not None and variant != expected_variant:
        raise ValueError(f"checkpoint {path} was trained as SAC variant {variant!r}, not {expected_variant!r}")
    trained_length = (data.get("env_kwargs") or {}).get("segment_length", 1.0)
    if expected_segment_length is not None and not math.isclose(float(trained_length), float(expected_segment_length)):
        raise ValueError(
            f"checkpoint {path} was trained on an arm with segment length {trained_length}, "
            f"not {expected_segment_length}; a policy only drives the arm it was trained on"
        )
    if expected_n_joints is not None and n_joints != int(expected_n_joints):
        raise ValueError(
            f"checkpoint {path} is for N = {n_joints} joints, but N = {expected_n_joints} was expected; "
            "a policy only drives the arm it was trained on"
        )
    if expected_actor is not None and actor_type != expected_actor:
        raise ValueError(f"checkpoint {path} holds a {actor_type!r} actor, but a {expected_actor!r} actor was expected")
    if actor_type not in ACTOR_TYPES:
        raise ValueError(f"checkpoint {path} holds an unknown actor type {actor_type!r}; known: {sorted(ACTOR_TYPES)}")
    try:
        config = SACConfig.from_dict(data["config"])
        actor = ACTOR_TYPES[actor_type](**data["actor_kwargs"])
        critic_meta = data["critic"]
        features = critic_meta.get("features")  # absent before critic_features existed
        critic = TwinQ(
            critic_meta["obs_dim"],
            critic_meta["action_dim"],
            critic_meta["hidden"],
            critic_meta["activation"],
            critic_meta["n_critics"],
            features=None if features is None else features_from_dict(features),
        )
        agent = SACAgent(actor, critic, config)
        agent.load_state_dict(data["state"])
    except (KeyError, TypeError, ValueError, RuntimeError) as error:
        raise ValueError(f"checkpoint {path} does not rebuild an agent: {type(error).__name__}: {error}") from error
    if actor.action_dim != n_joints:
        raise ValueError(f"checkpoint {path} says N = {n_joints}, but its actor outputs {actor.action_dim} actions")
    actor.eval()
    return Checkpoint(path=path, agent=agent, metadata={k: v for k, v in data.items() if k != "state"})


def policy_from_checkpoint(
    path: str | os.PathLike, expected_n_joints: int | None = None, expected_actor: str | None = None, **expected: Any
) -> DeterministicPolicy:
    """The checkpoint's deterministic policy: obs batch (B, 4+N) numpy -> actions (B, N) numpy.

    Usable directly as ``ikrl.evaluate.evaluate_policy(policy, n_joints, ...)``'s policy.
    ``expected``: ``load_checkpoint``'s keyword checks (variant, segment length).
    """
    return DeterministicPolicy(load_checkpoint(path, expected_n_joints, expected_actor, **expected).actor)
