"""Resume states of a SAC run (see ``ikrl.resume``): everything :class:`SACTrainer` needs to go on.

Between two episodes a trainer's state is: the agent (actor, critics, target critics, log alpha,
the optimisers' moments and step counts), the replay buffer (its rows, write position, size and
sampling generator), the random-action and exploration-noise numpy generators, the environment's
``np_random`` (the next episode's target), the torch generator of the policy's sampling noise,
the episode / env-step / update counters and the history rows. All of it is saved, so a resumed
run makes the same draws in the same order as an uninterrupted one: same final weights and
history, bit for bit (``tests/test_faults.py`` checks it). The running means over the last 20
episodes are rebuilt from the history rows.

A resume state is used only by the run it belongs to: same ``SACConfig``, N, seed, actor type
and environment settings; otherwise loading refuses, naming the file and what differs.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from ikrl import resume as common
from ikrl.sac.checkpoint import _plain

if TYPE_CHECKING:
    from ikrl.sac.train import SACTrainer

FORMAT = "ikrl.sac.resume"
FORMAT_VERSION = 1


def identity(trainer: SACTrainer) -> dict[str, Any]:
    """What must match for a resume state to belong to this run."""
    return {
        "config": trainer.config.to_dict(),
        "n_joints": trainer.n_joints,
        "seed": trainer.seed,
        "actor_type": trainer.agent.actor.actor_type,
        "env_kwargs": _plain(trainer.env_kwargs, "env_kwargs"),
    }


def _env_rng(trainer: SACTrainer) -> np.random.Generator:
    return trainer.env.unwrapped.np_random


def state_dict(trainer: SACTrainer) -> dict[str, Any]:
    buffer = trainer.buffer
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "identity": identity(trainer),
        "agent": trainer.agent.state_dict(),
        "buffer": {
            "rows": torch.from_numpy(buffer.data[: buffer.size].copy()),  # the unfilled rest is zeros
            "position": buffer.position,
            "size": buffer.size,
            "rng": common.rng_state(buffer.rng),
        },
        "rngs": {
            "random_action": common.rng_state(trainer._random_rng),
            "explore": common.rng_state(trainer._explore_rng),
            "env": common.rng_state(_env_rng(trainer)),
            "torch": trainer.generator.get_state(),
        },
        "counters": {"episode": trainer.episode, "env_steps": trainer.env_steps, "updates": trainer.updates},
        "rows": [dict(row) for row in trainer.rows],
        **_relabel_state(buffer),
    }


def _relabel_state(buffer) -> dict[str, Any]:
    """The relabeller's episode index (``SACConfig.relabel`` only; part of the buffer's state)."""
    if buffer.relabeller is None:
        return {}
    return {"relabel": buffer.relabeller.index.state_dict(np.array([buffer.size]))}


def save(trainer: SACTrainer, path: str | os.PathLike) -> Path:
    """Write the trainer's resume state atomically (call between episodes)."""
    return common.save_state(path, state_dict(trainer))


def load(trainer: SACTrainer, path: str | os.PathLike) -> common.ResumeInfo:
    """Put a freshly built trainer into the state saved at ``path``; refuse another run's state."""
    path = Path(path)
    data = common.load_state(path, FORMAT, FORMAT_VERSION)
    common.check_identity(path, data.get("identity", {}), identity(trainer))
    try:
        trainer.agent.load_state_dict(data["agent"])
        buffer, saved = trainer.buffer, data["buffer"]
        rows = saved["rows"].numpy()
        size = int(saved["size"])
        if rows.shape != (size, buffer.data.shape[1]) or size > buffer.capacity:
            raise ValueError(
                f"replay buffer rows of shape {tuple(rows.shape)}, expected ({size}, {buffer.data.shape[1]})"
            )
        buffer.data[:size] = rows
        buffer.data[size:] = 0.0
        buffer.size, buffer.position = size, int(saved["position"])
        common.set_rng_state(buffer.rng, saved["rng"])
        if buffer.relabeller is not None:
            buffer.relabeller.index.load_state_dict(data["relabel"])
        rngs = data["rngs"]
        common.set_rng_state(trainer._random_rng, rngs["random_action"])
        common.set_rng_state(trainer._explore_rng, rngs["explore"])
        common.set_rng_state(_env_rng(trainer), rngs["env"])
        trainer.generator.set_state(rngs["torch"])
        counters = data["counters"]
        trainer.episode = int(counters["episode"])
        trainer.env_steps = int(counters["env_steps"])
        trainer.updates = int(counters["updates"])
        trainer.rows = [dict(row) for row in data["rows"]]
    except (KeyError, TypeError, ValueError, RuntimeError, AttributeError) as error:
        raise ValueError(f"resume state {path} does not restore this run: {type(error).__name__}: {error}") from error
    if len(trainer.rows) != trainer.episode:
        raise ValueError(f"resume state {path} has {len(trainer.rows)} history rows for {trainer.episode} episodes")
    for row in trainer.rows[-trainer._recent_score.maxlen :]:
        trainer._recent_score.append(row["score_per_step"])
        trainer._recent_length.append(row["episode_length"])
    return common.ResumeInfo(path, "episode", trainer.episode, common.read_progress(path))
