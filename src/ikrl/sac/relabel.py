"""Hindsight goal relabelling (HER's "future" strategy, Andrychowicz et al. 2017) for the replay buffers.

This task's reward (eq. 4.2) is a function of two things a stored transition already holds: the
end effector after the action (``s'[2:4]``) and the target (``s[0:2]`` = ``s'[0:2]``; the
observation layout of ``ikrl.env``). So a transition can be replayed as if the arm had been sent
to another target. With ``SACConfig.relabel = {"strategy": "future", "k": k}`` every sampled
transition, with probability k / (k + 1), gets as its target the end effector reached after a
transition j of the same episode with j at or after it (j uniform over those, the transition
itself included), and its reward and ``terminated`` are recomputed for that target with the
environment's own ``compute_reward`` (normalisation, bonus, epsilon). A relabelled transition
whose new target was reached at j = i is a success, so the critic sees successes from the first
episodes on, which the sparse successes of a 400-step episode at large N rarely give it.

Relabelling happens when a minibatch is drawn; the stored rows keep their true targets. Its draws
(which rows, which later transition) come from the buffer's own generator after the minibatch
indices, so a seed's draws stay its own (and with ``relabel`` off nothing extra is drawn: runs
without it are unchanged).

:class:`EpisodeIndex` knows which stored transitions share an episode, for one ring buffer or a
population's S of them (leading seed axis). A transition still in a ring buffer has every later
transition of its episode in it too (they are newer), so its future goals are always stored; the
episode still running supplies the transitions stored so far.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from ikrl.env import PlanarArmConfig, compute_reward
from ikrl.sac.config import Relabel

TARGET = slice(0, 2)  # target x, y in an observation (ikrl.env)
END_EFFECTOR = slice(2, 4)  # end effector x, y


class EpisodeIndex:
    """Per slot of S ring buffers of ``capacity`` rows: the transition's global index (how many
    transitions its buffer received before it) and that of its episode's last transition (-1 while
    the episode runs)."""

    def __init__(self, n: int, capacity: int) -> None:
        self.capacity = int(capacity)
        self.global_index = np.zeros((n, self.capacity), dtype=np.int64)
        self.last = np.full((n, self.capacity), -1, dtype=np.int64)
        self.count = np.zeros(n, dtype=np.int64)  # transitions received, per buffer
        self.first = np.zeros(n, dtype=np.int64)  # global index of the running episode's first transition

    def add(self, members: np.ndarray, slots: np.ndarray) -> None:
        """Buffers ``members`` each wrote one transition at ``slots``."""
        self.global_index[members, slots] = self.count[members]
        self.last[members, slots] = -1
        self.count[members] += 1

    def end_episode(self, members: np.ndarray) -> None:
        """The running episode of each buffer in ``members`` ended with its latest transition."""
        for s in np.atleast_1d(members):
            last = int(self.count[s]) - 1  # Python ints: numpy's stubs do not know an element of an array is a scalar
            stored = np.arange(max(int(self.first[s]), last - self.capacity + 1), last + 1)
            self.last[s, stored % self.capacity] = last
            self.first[s] = self.count[s]

    def future(self, slots: np.ndarray, u: np.ndarray) -> np.ndarray:
        """For ``slots`` (S, B) of each buffer, the slots of a transition j of the same episode with
        j at or after it, j = i + floor(u (last - i + 1)) for ``u`` (S, B) uniform in [0, 1)."""
        seeds = np.arange(slots.shape[0])[:, None]
        i = self.global_index[seeds, slots]
        last = self.last[seeds, slots]
        last = np.where(last < 0, self.count[:, None] - 1, last)
        j = np.minimum(i + np.floor(u * (last - i + 1)).astype(np.int64), last)
        return j % self.capacity

    def state_dict(self, sizes: np.ndarray) -> dict[str, Any]:
        """The filled part of each buffer (``sizes`` rows) and the counters, as plain tensors / lists."""
        return {
            "global_index": [torch.from_numpy(self.global_index[s, :size].copy()) for s, size in enumerate(sizes)],
            "last": [torch.from_numpy(self.last[s, :size].copy()) for s, size in enumerate(sizes)],
            "count": self.count.tolist(),
            "first": self.first.tolist(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.global_index[:] = 0
        self.last[:] = -1
        for s, (index, last) in enumerate(zip(state["global_index"], state["last"], strict=True)):
            self.global_index[s, : len(index)] = index.numpy()
            self.last[s, : len(last)] = last.numpy()
        self.count[:] = state["count"]
        self.first[:] = state["first"]


class Relabeller:
    """Relabels minibatches of S buffers whose rows are ``[obs | action | reward | terminated | next_obs]``."""

    def __init__(
        self, relabel: Relabel, env_config: PlanarArmConfig, n: int, capacity: int, obs_dim: int, action_dim: int
    ):
        self.probability = relabel.probability
        self.env_config = env_config
        self.index = EpisodeIndex(n, capacity)
        o, a = int(obs_dim), int(action_dim)
        self._reward, self._terminated = o + a, o + a + 1
        next_obs = o + a + 2
        self._next_target = slice(next_obs + TARGET.start, next_obs + TARGET.stop)
        self._next_end_effector = slice(next_obs + END_EFFECTOR.start, next_obs + END_EFFECTOR.stop)

    def draw(self, rng: np.random.Generator, batch_size: int) -> np.ndarray:
        """A seed's draws for one minibatch (2, B): which rows to relabel, and which later transition."""
        return rng.random((2, batch_size))

    def relabel(
        self, data: np.ndarray, block: np.ndarray, slots: np.ndarray, draws: np.ndarray, active: np.ndarray
    ) -> None:
        """Relabel, in place, the minibatch ``block`` (S, B, width) gathered from ``data`` (S, capacity,
        width) at ``slots`` (S, B), with ``draws`` (S, 2, B) from :meth:`draw`; seeds not ``active`` (S,) untouched."""
        chosen = (draws[:, 0] < self.probability) & active[:, None]
        if not chosen.any():
            return
        future = self.index.future(slots, draws[:, 1])
        seeds = np.arange(data.shape[0])[:, None]
        goals = data[seeds, future, self._next_end_effector][chosen]  # (M, 2): where the arm got to at j
        rows = block[chosen]
        rows[:, TARGET] = goals
        rows[:, self._next_target] = goals
        reached = rows[:, self._next_end_effector]
        distance = np.hypot(reached[:, 0] - goals[:, 0], reached[:, 1] - goals[:, 1])
        reward, success = compute_reward(distance, self.env_config)
        rows[:, self._reward] = reward
        rows[:, self._terminated] = success
        block[chosen] = rows
