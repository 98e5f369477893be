"""The replay buffer: a fixed-capacity numpy ring of transitions (s, a, r, s', terminated).

One float32 row per transition, ``[obs | action | reward | terminated | next_obs]``, so a
minibatch is a single fancy-indexing gather; the tensors handed out share the memory of that
one (B, width) block. ``terminated`` is stored, not
``done``: a transition that ended only because the episode was truncated still bootstraps
(docs/thesis.md §8.1). Sampling draws indices uniformly with replacement from a seeded
``np.random.Generator``. With a ``Relabeller`` (``SACConfig.relabel``) the buffer also records
which rows share an episode (``end_episode`` closes one) and a sampled minibatch is relabelled
(``ikrl.sac.relabel``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import torch

if TYPE_CHECKING:
    from ikrl.sac.relabel import Relabeller

_ONE = np.zeros(1, dtype=np.int64)  # the single buffer as member 0 of a relabeller's seed axis


class Batch(NamedTuple):
    obs: torch.Tensor  # (B, obs_dim)
    action: torch.Tensor  # (B, action_dim)
    reward: torch.Tensor  # (B,)
    terminated: torch.Tensor  # (B,) 1.0 where s' is terminal
    next_obs: torch.Tensor  # (B, obs_dim)


class ReplayBuffer:
    """Ring buffer of ``capacity`` transitions; the oldest is overwritten once full."""

    def __init__(
        self,
        capacity: int,
        obs_dim: int,
        action_dim: int,
        rng: np.random.Generator,
        relabeller: Relabeller | None = None,
    ) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity, self.obs_dim, self.action_dim = int(capacity), int(obs_dim), int(action_dim)
        self.rng = rng
        o, a = self.obs_dim, self.action_dim
        self._obs = slice(0, o)
        self._action = slice(o, o + a)
        self._reward = o + a
        self._terminated = o + a + 1
        self._next_obs = slice(o + a + 2, 2 * o + a + 2)
        self.data = np.zeros((self.capacity, 2 * o + a + 2), dtype=np.float32)
        self.position = 0  # next row to write
        self.size = 0
        self.relabeller = relabeller

    def __len__(self) -> int:
        return self.size

    def add(self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray, terminated: bool) -> None:
        row = self.data[self.position]
        row[self._obs] = obs
        row[self._action] = action
        row[self._reward] = reward
        row[self._terminated] = terminated
        row[self._next_obs] = next_obs
        if self.relabeller is not None:
            self.relabeller.index.add(_ONE, np.array([self.position]))
        self.position = (self.position + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample_indices(self, batch_size: int) -> np.ndarray:
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        return self.rng.integers(0, self.size, size=batch_size)

    def end_episode(self) -> None:
        """The episode whose transitions were added last has ended (only relabelling needs to know)."""
        if self.relabeller is not None:
            self.relabeller.index.end_episode(_ONE)

    def sample(self, batch_size: int) -> Batch:
        """``batch_size`` transitions drawn uniformly with replacement (relabelled, with a relabeller), as torch tensors."""
        indices = self.sample_indices(batch_size)
        if self.relabeller is None:
            return self.batch(indices)
        draws = self.relabeller.draw(self.rng, batch_size)
        block = self.data[indices]
        self.relabeller.relabel(self.data[None], block[None], indices[None], draws[None], np.ones(1, dtype=bool))
        return self._as_batch(block)

    def batch(self, indices: np.ndarray) -> Batch:
        """The stored transitions at ``indices``, as they are (never relabelled)."""
        return self._as_batch(self.data[indices])  # one gather; the columns are views of it

    def _as_batch(self, block: np.ndarray) -> Batch:
        return Batch(
            obs=torch.from_numpy(block[:, self._obs]),
            action=torch.from_numpy(block[:, self._action]),
            reward=torch.from_numpy(block[:, self._reward]),
            terminated=torch.from_numpy(block[:, self._terminated]),
            next_obs=torch.from_numpy(block[:, self._next_obs]),
        )
