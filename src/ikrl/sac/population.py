"""Population training: every seed of a (variant, N) cell in one process, as one batched computation.

``train_population(config, n_joints, seeds)`` trains one independent SAC agent per seed, each
exactly as ``ikrl.sac.train.train_sac`` would train it alone -- the same random streams, spawned
from its own seed the same way (environment targets, initial weights, random actions,
exploration noise, minibatch indices, the policy's sampling noise), the same sequence of episodes
and updates -- but steps the S arms as one batch and updates the S agents as one stacked
computation (``ikrl.sac.stacked``), which costs a fraction of S separate runs.

Schedules:

* "episode" (Alg. 1): the seeds play their episodes in lockstep. A seed whose episode has ended
  waits (its arm is not stepped) until every seed's episode has ended; then each seed whose
  buffer holds more than ``start_buffer_size`` transitions does its ``train_iterations`` updates,
  all of them batched. Each seed's own sequence is Alg. 1's.
* "step": every seed steps every iteration (a seed whose episode ended starts the next one at
  once); every ``update_every`` env steps all seeds do ``gradient_steps`` batched updates.

A seed stops when it reaches ``n_episodes`` or ``max_env_steps`` (its arm is then no longer
stepped and its agent no longer updated). Nothing of one seed depends on which other seeds share
the population: a seed that does not act or update draws nothing from its streams.

Float arithmetic is batched, so a seed's numbers equal its single-seed run's to float tolerance,
not bit for bit (the tests compare draws exactly and gradients to tolerance). The same seeds and
config give the same outputs, run after run.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, ClassVar, cast

import numpy as np
import pandas as pd
import torch

from ikrl import resume as common
from ikrl.env import SeededArms, validate_env_args
from ikrl.sac import numpy_acting
from ikrl.sac.agent import STATS
from ikrl.sac.buffer import ReplayBuffer
from ikrl.sac.checkpoint import plain_data
from ikrl.sac.config import SACConfig
from ikrl.sac.learning_curve import LearningCurve, curve_identity
from ikrl.sac.loop import (
    ActorFactory,
    RunningMeans,
    TrainingResult,
    check_action_space,
    cuts_bootstrap,
    drive,
    history_row,
    non_finite_action,
    non_finite_reward,
    non_finite_update,
    runtime,
    seeded_run,
    torch_threads,
)
from ikrl.sac.policies import SquashedGaussian
from ikrl.sac.relabel import Relabeller
from ikrl.sac.stacked import PopulationAgent
from ikrl.tracking import MetricsLogger
from ikrl.validation import check_seeds


class EpisodesInProgress:
    """Per-seed accumulators of the episodes in progress."""

    FIELDS = ("reward", "length", "log_prob_sum", "log_prob_count", "stats_sum", "n_updates", "terminated", "distance")

    def __init__(self, n: int) -> None:
        self.reward = np.zeros(n)
        self.length = np.zeros(n, dtype=np.int64)
        self.log_prob_sum = np.zeros(n)
        self.log_prob_count = np.zeros(n, dtype=np.int64)
        self.stats_sum = np.zeros((len(STATS), n))
        self.n_updates = np.zeros(n, dtype=np.int64)
        self.terminated = np.zeros(n, dtype=bool)
        self.distance = np.zeros(n)

    def start(self, members: np.ndarray) -> None:
        for array in (self.reward, self.length, self.log_prob_sum, self.log_prob_count, self.n_updates,
                      self.terminated, self.distance):  # fmt: skip
            array[members] = 0
        self.stats_sum[:, members] = 0.0


class PopulationTrainer:
    """The state of S seeds' SAC runs and the loop that advances them; ``train_population`` drives it
    (``ikrl.sac.loop.drive``)."""

    RESUME_FORMAT: ClassVar[str] = "ikrl.sac.population.resume"
    RESUME_FORMAT_VERSION: ClassVar[int] = 1

    def __init__(
        self,
        config: SACConfig,
        n_joints: int,
        seeds: Sequence[int],
        *,
        env_kwargs: dict[str, Any] | None = None,
        make_actor: ActorFactory | None = None,
        learning_curve: LearningCurve | None = None,
    ) -> None:
        if not isinstance(config, SACConfig):
            raise TypeError(f"config must be a SACConfig, got {type(config).__name__}")
        if learning_curve is not None and not isinstance(learning_curve, LearningCurve):
            raise TypeError(f"learning_curve must be a LearningCurve, got {type(learning_curve).__name__}")
        self.config = config
        self.learning_curve = learning_curve
        self.n_joints = int(n_joints)
        self.seeds = check_seeds(seeds)
        self.n = len(self.seeds)
        self.env_kwargs = dict(env_kwargs or {})
        env_config = validate_env_args(self.n_joints, **self.env_kwargs)  # the environment's own checks
        check_action_space(env_config.action_space(), self.n_joints)
        obs_dim = int(env_config.observation_space().shape[0])
        self.obs_dim = obs_dim
        # Each seed's streams and agent, as SACTrainer makes them.
        runs = [seeded_run(seed, config, obs_dim, self.n_joints, make_actor, env_config) for seed in self.seeds]
        self.random_rngs = [run.random_rng for run in runs]
        self.explore_rngs = [run.explore_rng for run in runs]
        self.generators = [run.generator for run in runs]
        self.agents = [run.agent for run in runs]
        env_seeds, buffer_rngs = [run.env_seed for run in runs], [run.buffer_rng for run in runs]
        self.population = PopulationAgent(self.agents, config, self.generators, config.torch_device())
        # One observation per seed: on the CPU numpy's cost per op is far below torch's (ikrl.sac.numpy_acting).
        self.acts_in_numpy = self.population.device.type == "cpu"
        self.arms = SeededArms(env_config, env_seeds)
        relabeller = None
        if config.relabel is not None:
            relabeller = Relabeller(config.relabel, env_config, self.n, config.buffer_size, obs_dim, self.n_joints)
        self.buffer = ReplayBuffer(config.buffer_size, obs_dim, self.n_joints, buffer_rngs, relabeller)

        self.episode = np.zeros(self.n, dtype=np.int64)  # episodes finished, per seed
        self.env_steps = np.zeros(self.n, dtype=np.int64)
        self.updates = np.zeros(self.n, dtype=np.int64)
        self.rows: list[list[dict[str, float]]] = [[] for _ in self.seeds]
        self.running = [RunningMeans() for _ in self.seeds]
        self.obs = np.zeros((self.n, obs_dim), dtype=np.float32)
        self.playing = np.zeros(self.n, dtype=bool)  # an episode in progress
        self.episodes = EpisodesInProgress(self.n)

    # ------------------------------------------------------------------ state

    @property
    def done_mask(self) -> np.ndarray:
        limit = self.config.max_env_steps
        done = self.episode >= self.config.n_episodes
        return done | (self.env_steps >= limit) if limit is not None else done

    @property
    def done(self) -> bool:
        return bool(self.done_mask.all())

    @property
    def completed(self) -> int:
        return int(self.episode.min())

    def rows_by_seed(self) -> list[list[dict[str, float]]]:
        return self.rows

    def history(self, s: int) -> pd.DataFrame:
        return pd.DataFrame(self.rows[s])

    def result(self, s: int, wall_seconds: float) -> TrainingResult:
        """Seed s's run as ``train_sac`` returns it (call ``sync_agents`` first)."""
        return TrainingResult(self.agents[s], self.history(s), self.config, self.n_joints, self.seeds[s],
                              int(self.episode[s]), int(self.env_steps[s]), int(self.updates[s]), wall_seconds,
                              self.env_kwargs)  # fmt: skip

    def sync_agents(self) -> None:
        """Write every seed's state into its single-seed ``SACAgent`` (``self.agents``), e.g. to save it."""
        for s, agent in enumerate(self.agents):
            self.population.write_back(s, agent)

    def identity(self) -> dict[str, Any]:
        """What must match for a saved state to belong to this population (``ikrl.sac.resume`` checks it)."""
        return {
            "config": self.config.to_dict(),
            "n_joints": self.n_joints,
            "seeds": list(self.seeds),
            "actor_type": self.agents[0].actor.actor_type,
            "env_kwargs": plain_data(self.env_kwargs, "env_kwargs"),
            **curve_identity(self.learning_curve),
        }

    def state_dict(self) -> dict[str, Any]:
        """Everything the population draws from and has learnt, between two rounds (see ``ikrl.sac.resume``).

        Per seed (lists in seed order): ``agents`` (each the single-seed ``SACAgent.state_dict``),
        ``buffer`` rows, write positions, sampling generators (and the relabeller's episode index),
        ``rngs`` and ``counters`` as ``SACTrainer.state_dict`` has them, the history ``rows``; and
        ``in_progress``: the arms' poses, targets and steps, the observations and the accumulators of
        the episodes being played. Plain tensors and containers, so ``torch.load(weights_only=True)``
        reads it; its tensors may share memory with the trainer, as torch's ``state_dict`` does.
        """
        self.sync_agents()
        arms, e = self.arms, self.episodes
        return {
            "agents": [agent.state_dict() for agent in self.agents],
            "buffer": self.buffer.state_dict(),
            "rngs": {
                "random_action": [common.rng_state(rng) for rng in self.random_rngs],
                "explore": [common.rng_state(rng) for rng in self.explore_rngs],
                "env": [common.rng_state(rng) for rng in arms.rngs],
                "torch": [generator.get_state() for generator in self.generators],
            },
            "counters": {
                "episode": self.episode.tolist(),
                "env_steps": self.env_steps.tolist(),
                "updates": self.updates.tolist(),
            },
            "rows": [[dict(row) for row in rows] for rows in self.rows],
            "in_progress": {
                "obs": torch.from_numpy(self.obs.copy()),
                "playing": self.playing.tolist(),
                "q": torch.from_numpy(arms.q.copy()),
                "target": torch.from_numpy(arms.target.copy()),
                "steps": arms.steps.tolist(),
                "episodes": {name: torch.from_numpy(np.array(getattr(e, name))) for name in EpisodesInProgress.FIELDS},
            },
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Put this population (of the same config, N, seeds, actor) into ``state`` (from :meth:`state_dict`).

        KeyError, TypeError, ValueError or RuntimeError where ``state`` does not fit it."""
        for s, (agent, saved) in enumerate(zip(self.agents, state["agents"], strict=True)):
            agent.load_state_dict(saved)
            self.population.read_from(s, agent)
        arms, e = self.arms, self.episodes
        self.buffer.load_state_dict(state["buffer"])
        rngs = state["rngs"]
        for group, saved_states in ((self.random_rngs, rngs["random_action"]), (self.explore_rngs, rngs["explore"]),
                                    (arms.rngs, rngs["env"])):  # fmt: skip
            for rng, rng_state in zip(group, saved_states, strict=True):
                common.set_rng_state(rng, rng_state)
        for generator, generator_state in zip(self.generators, rngs["torch"], strict=True):
            generator.set_state(generator_state)
        counters = state["counters"]
        self.episode[:], self.env_steps[:], self.updates[:] = (
            counters["episode"],
            counters["env_steps"],
            counters["updates"],
        )
        self.rows = [[dict(row) for row in rows] for rows in state["rows"]]
        if [len(rows) for rows in self.rows] != self.episode.tolist():
            raise ValueError(f"{[len(rows) for rows in self.rows]} history rows for {self.episode.tolist()} episodes")
        for running, rows in zip(self.running, self.rows):
            running.restore(rows)
        progress = state["in_progress"]
        self.obs[:] = progress["obs"].numpy()
        self.playing[:] = progress["playing"]
        arms.q[:], arms.target[:] = progress["q"].numpy(), progress["target"].numpy()
        arms.steps[:] = progress["steps"]
        for name in EpisodesInProgress.FIELDS:
            getattr(e, name)[...] = progress["episodes"][name].numpy()

    # ------------------------------------------------------------------ the loop

    def advance(self) -> list[tuple[int, dict[str, float]]]:
        """One round: the episode schedule plays one episode of every unfinished seed (lockstep) and
        its updates; the step schedule takes one env step of every unfinished seed (and its updates).
        Returns the (seed index, history row) of every episode that ended, in order."""
        with runtime(self.config):
            if self.config.schedule == "episode":
                return self._episode_round()
            return self._step_round()

    def _episode_round(self) -> list[tuple[int, dict[str, float]]]:
        config = self.config
        members = np.flatnonzero(~self.done_mask)
        self._start(members)
        limit = config.max_env_steps if config.max_env_steps is not None else math.inf
        while self.playing.any():
            stepped = np.flatnonzero(self.playing)
            terminated, truncated = self._step(stepped)
            ended = terminated | truncated | (self.env_steps[stepped] >= limit)
            self.playing[stepped[ended]] = False
            self.buffer.end_episode(stepped[ended])
        updating = np.zeros(self.n, dtype=bool)
        updating[members] = self.buffer.size[members] > config.start_buffer_size
        if updating.any():
            for _ in range(config.train_iterations):
                self._update(updating)
        return [(int(s), self._finish(int(s))) for s in members]

    def _step_round(self) -> list[tuple[int, dict[str, float]]]:
        config = self.config
        self._start(np.flatnonzero(~self.done_mask & ~self.playing))
        stepped = np.flatnonzero(self.playing)
        terminated, truncated = self._step(stepped)
        # every stepping seed has taken the same number of env steps since they all started together
        updating = np.zeros(self.n, dtype=bool)
        due = (self.env_steps[stepped] % config.update_every == 0) & (
            self.buffer.size[stepped] > config.start_buffer_size
        )
        updating[stepped[due]] = True
        if updating.any():
            for _ in range(config.gradient_steps):
                self._update(updating)
        limit = config.max_env_steps if config.max_env_steps is not None else math.inf
        ended = stepped[terminated | truncated | (self.env_steps[stepped] >= limit)]
        self.playing[ended] = False
        self.buffer.end_episode(ended)
        return [(int(s), self._finish(int(s))) for s in ended]

    def _start(self, members: np.ndarray) -> None:
        if len(members):
            self.obs[members] = self.arms.reset(members)
            self.episodes.start(members)
            self.playing[members] = True
            self.population.policy.train()

    def _step(self, members: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One env step of the seeds ``members`` (indices): act, step, store; (terminated, truncated)."""
        config, episodes = self.config, self.episodes
        actions = np.zeros((len(members), self.n_joints), dtype=np.float32)
        random = self.env_steps[members] < config.random_steps
        for r in np.flatnonzero(random):
            actions[r] = self.random_rngs[members[r]].uniform(-1.0, 1.0, self.n_joints).astype(np.float32)
        policy = np.flatnonzero(~random)
        if len(policy):
            acting = members[policy]
            noise = np.zeros((self.n, self.population.output_dim), dtype=np.float32)
            for s in acting:
                noise[s] = self.explore_rngs[s].standard_normal(self.population.output_dim, dtype=np.float32)
            # exploration "mean": the thesis code's acting (docs/thesis.md §8.2), for the ablation
            y, log_prob = self.act(self.obs, noise, acting, mean=config.exploration == "mean")
            actions[policy] = y
            episodes.log_prob_sum[acting] += log_prob[acting]
            episodes.log_prob_count[acting] += 1
            if not np.isfinite(actions[policy]).all():
                i = int(np.flatnonzero(~np.isfinite(actions[policy]).all(axis=1))[0])
                bad = int(acting[i])
                step = episodes.length[bad] + 1
                raise non_finite_action(f"seed {self.seeds[bad]}: ", actions[policy[i]], self.episode[bad] + 1, step,
                                        self.updates[bad])  # fmt: skip
        next_obs, reward, terminated, truncated, distance = self.arms.step(members, actions)
        if not np.isfinite(reward).all():
            i = int(np.flatnonzero(~np.isfinite(reward))[0])
            bad = int(members[i])
            raise non_finite_reward(f"seed {self.seeds[bad]}: ", reward[i], self.episode[bad] + 1,
                                    episodes.length[bad] + 1)  # fmt: skip
        self.buffer.add(
            members, self.obs[members], actions, reward, next_obs, cuts_bootstrap(config, terminated, truncated)
        )
        self.obs[members] = next_obs
        episodes.reward[members] += reward
        episodes.length[members] += 1
        episodes.terminated[members] = terminated
        episodes.distance[members] = distance
        self.env_steps[members] += 1
        return terminated, truncated

    def act(
        self, obs: np.ndarray, noise: np.ndarray, acting: np.ndarray, mean: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """``PopulationAgent.act``, in numpy where ``acts_in_numpy``."""
        if self.acts_in_numpy:
            return numpy_acting.act_population(self.population, obs, noise, acting, mean)
        return self.population.act(obs, noise, acting, mean)

    def _update(self, active: np.ndarray) -> None:
        stats = self.population.update(self.buffer.sample(self.config.batch_size, active), active)
        self.updates[active] += 1
        self.episodes.n_updates[active] += 1
        for s in np.flatnonzero(active & ~np.isfinite(stats).all(axis=0)):
            raise non_finite_update(f"seed {self.seeds[s]}: ", stats[:, s].tolist(), self.episode[s] + 1,
                                    self.episodes.n_updates[s], self.updates[s])  # fmt: skip
        self.episodes.stats_sum[:, active] += stats[:, active]

    def _finish(self, s: int) -> dict[str, float]:
        """Close seed s's episode: its history row (``SACTrainer.run_episode``'s columns)."""
        e = self.episodes
        episode = int(self.episode[s]) + 1
        row = history_row(
            prefix=f"seed {self.seeds[s]}: ",
            episode=episode,
            env_steps=int(self.env_steps[s]),
            updates=int(self.updates[s]),
            length=int(e.length[s]),
            total_reward=float(e.reward[s]),
            terminated=bool(e.terminated[s]),
            distance=float(e.distance[s]),
            log_prob_sum=float(e.log_prob_sum[s]),
            log_prob_count=int(e.log_prob_count[s]),
            stats_sum=e.stats_sum[:, s],
            n_updates=int(e.n_updates[s]),
            alpha=float(self.population.alpha[s]),
            running=self.running[s],
        )
        self.episode[s] = episode
        if self.learning_curve is not None:
            previous = int(self.rows[s][-1]["env_steps"]) if self.rows[s] else 0  # ints in the rows
            env_steps = int(row["env_steps"])
            last = bool(self.done_mask[s])  # seed s's last episode: its curve ends at the policy it returns
            if self.learning_curve.due(previous, env_steps, last):
                policy = cast(SquashedGaussian, self.agents[s].actor.policy)  # PopulationAgent checked it has one
                self.population.policy.write_back(s, policy)  # seed s's current weights
            row |= self.learning_curve.columns(
                self.agents[s].actor, self.n_joints, self.env_kwargs, previous, env_steps, last
            )
        self.rows[s].append(row)
        return row


def train_population(
    config: SACConfig,
    n_joints: int,
    seeds: Sequence[int],
    *,
    env_kwargs: dict[str, Any] | None = None,
    loggers: Sequence[MetricsLogger | None] | None = None,
    progress: bool | None = None,
    make_actor: ActorFactory | None = None,
    checkpoints: Sequence[str | Path] | None = None,
    resume: str | Path | None = None,
    checkpoint_interval: int = 0,
    on_resume: Callable[[common.ResumeInfo], None] | None = None,
    learning_curve: LearningCurve | None = None,
) -> list[TrainingResult]:
    """Train one SAC agent per seed on ``ikrl/PlanarArm-v0`` as one population; a result per seed.

    ``loggers[i].log_metrics(row, step=episode)`` gets seed i's history rows as ``train_sac``'s
    logger does. ``checkpoints[i]``: where seed i's final checkpoint is written (the single-seed
    format, loadable alone by ``policy_from_checkpoint``).

    ``resume``: a resume-state file of the whole population. If it exists the run continues from
    it (``on_resume`` gets its :class:`ikrl.resume.ResumeInfo`, ``completed`` = the fewest episodes
    of any seed; the restored rows are replayed into the loggers); with ``checkpoint_interval`` > 0
    it is rewritten whenever the slowest seed passes a multiple of that many episodes. A resumed
    run ends with the same weights and histories as an uninterrupted one, bit for bit. The caller
    deletes it (``ikrl.resume.discard``) once its outputs are written.

    ``learning_curve``: evaluate each seed's policy on the grid as it learns (``ikrl.sac.learning_curve``).
    """
    seeds = check_seeds(seeds)
    for name, values in (("loggers", loggers), ("checkpoints", checkpoints)):
        if values is not None and len(values) != len(seeds):
            raise ValueError(f"{name} has {len(values)} entries for {len(seeds)} seeds")
    start = time.perf_counter()
    with torch_threads(config.torch_threads):
        trainer = PopulationTrainer(
            config, n_joints, seeds, env_kwargs=env_kwargs, make_actor=make_actor, learning_curve=learning_curve
        )
        drive(trainer, loggers if loggers is not None else [None] * len(seeds),
              description=f"SAC N={n_joints} seeds={seeds}", progress=progress, resume=resume,
              checkpoint_interval=checkpoint_interval, on_resume=on_resume)  # fmt: skip
        trainer.sync_agents()
    wall = time.perf_counter() - start
    results = [trainer.result(s, wall) for s in range(trainer.n)]
    if checkpoints is not None:
        for result, path in zip(results, checkpoints):
            result.save_checkpoint(path)
    return results
