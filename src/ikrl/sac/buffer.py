"""The replay buffer: a fixed-capacity numpy ring of transitions (s, a, r, s', terminated) per seed.

One buffer for both trainers: a leading seed axis of S rings (S = 1 for the single-seed trainer),
each with its own write position, size and sampling generator, so a seed's buffer fills and
samples exactly as it would alone. One float32 row per transition,
``[obs | action | reward | terminated | next_obs]``, so a minibatch is a single fancy-indexing
gather; the tensors handed out share the memory of that one (S, B, width) block. ``terminated``
is stored, not ``done``: a transition that ended only because the episode was truncated still
bootstraps (docs/thesis.md §8.1). Sampling draws indices uniformly with replacement. With a
``Relabeller`` (``SACConfig.relabel``) the buffer also records which rows share an episode
(``end_episode`` closes one) and a sampled minibatch is relabelled (``ikrl.sac.relabel``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import torch

from ikrl import resume as common

if TYPE_CHECKING:
    from ikrl.sac.relabel import Relabeller


class Batch(NamedTuple):
    """A minibatch, (B, ...) per field, or (S, B, ...) with a seed axis."""

    obs: torch.Tensor  # (B, obs_dim)
    action: torch.Tensor  # (B, action_dim)
    reward: torch.Tensor  # (B,)
    terminated: torch.Tensor  # (B,) 1.0 where s' is terminal
    next_obs: torch.Tensor  # (B, obs_dim)

    def seed(self, s: int) -> Batch:
        """Seed s's minibatch of a batch with a seed axis."""
        return Batch(*(t[s] for t in self))


class ReplayBuffer:
    """S ring buffers of ``capacity`` transitions, seed s's sampled with ``rngs[s]``; the oldest row is
    overwritten once a ring is full. Methods name the seeds they act on (``members``: indices)."""

    def __init__(
        self,
        capacity: int,
        obs_dim: int,
        action_dim: int,
        rngs: list[np.random.Generator],
        relabeller: Relabeller | None = None,
    ) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.n, self.capacity, self.obs_dim, self.action_dim = len(rngs), int(capacity), int(obs_dim), int(action_dim)
        self.rngs = rngs
        self.relabeller = relabeller
        o, a = self.obs_dim, self.action_dim
        self.columns: dict[str, slice | int] = {
            "obs": slice(0, o),
            "action": slice(o, o + a),
            "reward": o + a,
            "terminated": o + a + 1,
            "next_obs": slice(o + a + 2, 2 * o + a + 2),
        }
        self.width = 2 * o + a + 2
        self.data = np.zeros((self.n, self.capacity, self.width), dtype=np.float32)
        self.position = np.zeros(self.n, dtype=np.int64)  # the next row to write, per seed
        self.size = np.zeros(self.n, dtype=np.int64)
        self._seed_axis = np.arange(self.n)[:, None]

    def add(self, members: np.ndarray, obs, action, reward, next_obs, terminated) -> None:
        """One transition for each seed of ``members``: arrays with a leading axis of len(members), or one
        transition's values when ``members`` is a single seed."""
        position = self.position[members]
        rows = self.data[members, position]
        column = self.columns
        rows[:, column["obs"]] = obs
        rows[:, column["action"]] = action
        rows[:, column["reward"]] = reward
        rows[:, column["terminated"]] = terminated
        rows[:, column["next_obs"]] = next_obs
        self.data[members, position] = rows
        if self.relabeller is not None:
            self.relabeller.index.add(members, position)
        self.position[members] = (position + 1) % self.capacity
        self.size[members] = np.minimum(self.size[members] + 1, self.capacity)

    def end_episode(self, members: np.ndarray) -> None:
        """The running episodes of ``members`` have ended (only relabelling needs to know)."""
        if self.relabeller is not None and len(members):
            self.relabeller.index.end_episode(members)

    def sample(self, batch_size: int, active: np.ndarray) -> Batch:
        """Seed s's minibatch, (S, B, ...), from its own generator where the bool mask ``active`` is set
        (relabelled, with a relabeller); row 0 (unused) elsewhere, drawing nothing."""
        indices = np.zeros((self.n, batch_size), dtype=np.int64)
        relabeller = self.relabeller
        draws = np.ones((self.n, 2, batch_size)) if relabeller is not None else None
        for s in np.flatnonzero(active):
            if self.size[s] == 0:
                raise ValueError("cannot sample from an empty replay buffer")
            indices[s] = self.rngs[s].integers(0, self.size[s], size=batch_size)
            if relabeller is not None and draws is not None:  # both or neither
                draws[s] = relabeller.draw(self.rngs[s], batch_size)
        block = self.data[self._seed_axis, indices]
        if relabeller is not None and draws is not None:
            relabeller.relabel(self.data, block, indices, draws, active)
        return self.as_batch(block)

    def as_batch(self, block: np.ndarray) -> Batch:
        """Rows (..., width) as a ``Batch`` of tensors that view them."""
        return Batch(**{name: torch.from_numpy(block[..., column]) for name, column in self.columns.items()})

    def state_dict(self) -> dict[str, Any]:
        """Each seed's filled rows (the unfilled rest is zeros), write position and generator, and the
        relabeller's episode index; tensors may share memory with the buffer."""
        state = {
            "rows": [torch.from_numpy(self.data[s, : self.size[s]].copy()) for s in range(self.n)],
            "position": self.position.tolist(),
            "rngs": [common.rng_state(rng) for rng in self.rngs],
        }
        if self.relabeller is not None:
            state["relabel"] = self.relabeller.index.state_dict(self.size)
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.data[:] = 0.0
        for s, rows in enumerate(state["rows"]):
            rows = rows.numpy()
            if rows.ndim != 2 or rows.shape[1] != self.width or rows.shape[0] > self.capacity:
                raise ValueError(
                    f"replay rows of shape {tuple(rows.shape)}, expected (<= {self.capacity}, {self.width})"
                )
            self.data[s, : rows.shape[0]] = rows
            self.size[s] = rows.shape[0]
        self.position[:] = state["position"]
        for rng, rng_state in zip(self.rngs, state["rngs"], strict=True):
            common.set_rng_state(rng, rng_state)
        if self.relabeller is not None:
            self.relabeller.index.load_state_dict(state["relabel"])
