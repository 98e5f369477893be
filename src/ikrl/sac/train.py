"""The SAC training loop: one environment, one epoch = one episode (thesis Alg. 1).

``train_sac(config, n_joints, seed)`` runs ``config.n_episodes`` episodes (or stops at
``config.max_env_steps``) and returns a :class:`TrainingResult` with the agent and the
per-episode history. The episode lives in :class:`SACTrainer` (state + ``run_episode``); what goes
around it (resume, periodic resume states, loggers, the progress bar) is ``ikrl.sac.loop.drive``,
which drives the population trainer too.

This is the readable reference, one seed top to bottom (``SACAgent.update`` the update, a gymnasium
environment): ``ikrl.sac.population`` trains S seeds as one batched computation, and the tests hold
each of its seeds to this trainer's run of that seed (draws exactly, numbers to float tolerance).

Per episode the history (and the logger, one ``log_metrics`` call) gets: ``score_per_step``
(mean reward per step), ``episode_length``, ``success``, ``return``, ``final_distance``,
``log_prob`` (mean log pi of the actions sampled in the episode), ``alpha`` (at the episode's
end), the means over the episode's updates of ``critic_loss``, ``actor_loss``, ``alpha_loss``,
``q_value``, ``td_target`` (NaN in the history and left out of the logger when no update ran),
``n_updates``, the cumulative ``env_steps`` and ``updates``, and the running means over the last
20 episodes ``score_per_step_mean20`` and ``episode_length_mean20`` (as the thesis plots them).

Reproducibility: the run's seed spawns (numpy ``SeedSequence``) the env's reset seed, the replay
buffer's generator, the random-action generator, the exploration-noise generator (acting, see
``SACTrainer.explore``), the network initialisation seed (under ``torch.random.fork_rng``, so the
caller's global torch RNG is untouched) and a ``torch.Generator`` for the policy's sampling noise
in the updates. Same config + seed -> the same history on one machine.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, ClassVar, cast

import gymnasium
import numpy as np
import pandas as pd
import torch

import ikrl
from ikrl import resume as common
from ikrl.env import PlanarArmEnv
from ikrl.resume import ResumeInfo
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
from ikrl.sac.relabel import Relabeller
from ikrl.tracking import MetricsLogger

ONE = np.zeros(1, dtype=np.int64)  # the run, as the members of its buffer
ACTIVE = np.ones(1, dtype=bool)


class SACTrainer:
    """The state of one training run and its episode step; ``train_sac`` drives it (``ikrl.sac.loop.drive``)."""

    RESUME_FORMAT: ClassVar[str] = "ikrl.sac.resume"
    RESUME_FORMAT_VERSION: ClassVar[int] = 2  # 2: the buffer entry is ReplayBuffer.state_dict (lists of one seed)

    def __init__(
        self,
        config: SACConfig,
        n_joints: int,
        seed: int,
        *,
        env_kwargs: dict[str, Any] | None = None,
        make_actor: ActorFactory | None = None,
        learning_curve: LearningCurve | None = None,
    ) -> None:
        if not isinstance(config, SACConfig):
            raise TypeError(f"config must be a SACConfig, got {type(config).__name__}")
        if learning_curve is not None and not isinstance(learning_curve, LearningCurve):
            raise TypeError(f"learning_curve must be a LearningCurve, got {type(learning_curve).__name__}")
        if config.device != "cpu":
            raise ValueError(
                f"SACConfig.device {config.device!r}: the single-seed trainer runs on the CPU; "
                "population training (train_population, `ikrl train-sac --seeds`) runs on a GPU"
            )
        self.config = config
        self.n_joints = int(n_joints)
        self.seed = int(seed)
        self.env_kwargs = dict(env_kwargs or {})
        self.learning_curve = learning_curve
        self.env = gymnasium.make(ikrl.ENV_ID, n_joints=self.n_joints, **self.env_kwargs)
        try:
            self._build(config, make_actor)
        except BaseException:
            self.env.close()
            raise

    def _build(self, config: SACConfig, make_actor: ActorFactory | None = None) -> None:
        # gymnasium types the wrapped env as any Env: the arm's spaces are Boxes, its config is a PlanarArmConfig
        check_action_space(cast(gymnasium.spaces.Box, self.env.action_space), self.n_joints)
        obs_dim = int(cast(tuple[int, ...], self.env.observation_space.shape)[0])
        env_config = cast(PlanarArmEnv, self.env.unwrapped).config

        run = seeded_run(self.seed, config, obs_dim, self.n_joints, make_actor, env_config)
        self._env_seed, self._random_rng, self._explore_rng = run.env_seed, run.random_rng, run.explore_rng
        self.generator, self.agent = run.generator, run.agent
        self.acts_in_numpy = numpy_acting.mirrors(self.agent.actor)
        relabeller = None
        if config.relabel is not None:
            relabeller = Relabeller(config.relabel, env_config, 1, config.buffer_size, obs_dim, self.n_joints)
        # the buffer of a population, of one seed: this run is its seed 0 (ONE)
        self.buffer = ReplayBuffer(config.buffer_size, obs_dim, self.n_joints, [run.buffer_rng], relabeller)

        self.episode = 0  # episodes finished
        self.env_steps = 0
        self.updates = 0
        self.rows: list[dict[str, float]] = []
        self.running = RunningMeans()

    @property
    def done(self) -> bool:
        limit = self.config.max_env_steps
        return self.episode >= self.config.n_episodes or (limit is not None and self.env_steps >= limit)

    @property
    def completed(self) -> int:
        return self.episode

    def rows_by_seed(self) -> list[list[dict[str, float]]]:
        return [self.rows]

    # ------------------------------------------------------------------ state

    def identity(self) -> dict[str, Any]:
        """What must match for a saved state to belong to this run (``ikrl.sac.resume`` checks it)."""
        return {
            "config": self.config.to_dict(),
            "n_joints": self.n_joints,
            "seed": self.seed,
            "actor_type": self.agent.actor.actor_type,
            "env_kwargs": plain_data(self.env_kwargs, "env_kwargs"),
            **curve_identity(self.learning_curve),
        }

    def state_dict(self) -> dict[str, Any]:
        """Everything the run goes on from, between two episodes (see ``ikrl.sac.resume``).

        ``agent`` (``SACAgent.state_dict``), ``buffer`` (``ReplayBuffer.state_dict``: its filled rows,
        write position and sampling generator, the relabeller's episode index), ``rngs`` (random actions,
        exploration noise, the environment's targets, the torch generator of the policy's sampling
        noise), ``counters`` (episodes, env steps, updates) and
        the history ``rows``. Plain tensors and containers, so ``torch.load(weights_only=True)``
        reads it. As with torch's ``state_dict`` its tensors may share memory with the trainer:
        save or deep-copy it before the trainer goes on.
        """
        return {
            "agent": self.agent.state_dict(),
            "buffer": self.buffer.state_dict(),
            "rngs": {
                "random_action": common.rng_state(self._random_rng),
                "explore": common.rng_state(self._explore_rng),
                "env": common.rng_state(self.env.unwrapped.np_random),
                "torch": self.generator.get_state(),
            },
            "counters": {"episode": self.episode, "env_steps": self.env_steps, "updates": self.updates},
            "rows": [dict(row) for row in self.rows],
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Put this trainer (of the same run: config, N, seed, actor) into ``state`` (from :meth:`state_dict`).

        KeyError, TypeError, ValueError or RuntimeError where ``state`` does not fit this trainer."""
        self.agent.load_state_dict(state["agent"])
        self.buffer.load_state_dict(state["buffer"])
        rngs = state["rngs"]
        common.set_rng_state(self._random_rng, rngs["random_action"])
        common.set_rng_state(self._explore_rng, rngs["explore"])
        common.set_rng_state(self.env.unwrapped.np_random, rngs["env"])
        self.generator.set_state(rngs["torch"])
        counters = state["counters"]
        self.episode = int(counters["episode"])
        self.env_steps = int(counters["env_steps"])
        self.updates = int(counters["updates"])
        self.rows = [dict(row) for row in state["rows"]]
        if len(self.rows) != self.episode:
            raise ValueError(f"{len(self.rows)} history rows for {self.episode} episodes")
        self.running.restore(self.rows)

    @property
    def history(self) -> pd.DataFrame:
        return pd.DataFrame(self.rows)

    def close(self) -> None:
        self.env.close()

    def result(self, wall_seconds: float) -> TrainingResult:
        return TrainingResult(
            agent=self.agent,
            history=self.history,
            config=self.config,
            n_joints=self.n_joints,
            seed=self.seed,
            episodes=self.episode,
            env_steps=self.env_steps,
            updates=self.updates,
            wall_seconds=wall_seconds,
            env_kwargs=self.env_kwargs,
        )

    # ------------------------------------------------------------------ one episode

    def advance(self) -> list[tuple[int, dict[str, float]]]:
        """One episode, as the driver (``ikrl.sac.loop.drive``) takes it: [(0, its history row)]."""
        return [(0, self.run_episode())]

    def run_episode(self) -> dict[str, float]:
        """Play one episode (sampled actions), updating by the schedule; returns its history row.

        Runs under the config's runtime settings (``ikrl.sac.loop.runtime``), restored afterwards."""
        with runtime(self.config):
            return self._run_episode()

    def _run_episode(self) -> dict[str, float]:
        config, agent, buffer, actor = self.config, self.agent, self.buffer, self.agent.actor
        episode = self.episode + 1
        step_schedule = config.schedule == "step"
        limit = config.max_env_steps if config.max_env_steps is not None else math.inf
        obs, info = self.env.reset(seed=self._env_seed if self.episode == 0 else None)
        self._stats_sum = [0.0] * len(STATS)
        n_updates = 0
        total_reward = 0.0
        log_prob_sum, log_prob_count = 0.0, 0
        length = 0
        terminated = False
        actor.train()
        while True:
            if self.env_steps < config.random_steps:
                action = self._random_rng.uniform(-1.0, 1.0, self.n_joints).astype(np.float32)
            else:
                action, log_prob = self.explore(obs)
                if config.exploration == "mean":  # the thesis code's acting (docs/thesis.md §8.2), for the ablation
                    with torch.inference_mode():
                        action = actor.deterministic(torch.from_numpy(obs).unsqueeze(0))[0].numpy()
                log_prob_sum += log_prob
                log_prob_count += 1
                if not np.isfinite(action).all():
                    raise non_finite_action("", action, episode, length + 1, self.updates)
            next_obs, reward, terminated, truncated, info = self.env.step(action)
            reward = float(reward)  # PlanarArmEnv's reward is a float already (gymnasium types it SupportsFloat)
            if not math.isfinite(reward):
                raise non_finite_reward("", reward, episode, length + 1)
            buffer.add(ONE, obs, action, reward, next_obs, cuts_bootstrap(config, terminated, truncated))
            obs = next_obs
            total_reward += reward
            length += 1
            self.env_steps += 1
            if (
                step_schedule
                and self.env_steps % config.update_every == 0
                and buffer.size[0] > config.start_buffer_size
            ):
                for _ in range(config.gradient_steps):
                    n_updates += 1
                    self._update(episode, n_updates)
            if terminated or truncated or self.env_steps >= limit:
                break
        buffer.end_episode(ONE)
        if not step_schedule and buffer.size[0] > config.start_buffer_size:
            for _ in range(config.train_iterations):
                n_updates += 1
                self._update(episode, n_updates)

        row = history_row(
            prefix="",
            episode=episode,
            env_steps=self.env_steps,
            updates=self.updates,
            length=length,
            total_reward=total_reward,
            terminated=terminated,
            distance=float(info["distance"]),
            log_prob_sum=log_prob_sum,
            log_prob_count=log_prob_count,
            stats_sum=self._stats_sum,
            n_updates=n_updates,
            alpha=agent.alpha,
            running=self.running,
        )
        self.episode = episode
        if self.learning_curve is not None:
            previous = int(self.rows[-1]["env_steps"]) if self.rows else 0  # an int in the row
            row |= self.learning_curve.columns(actor, self.n_joints, self.env_kwargs, previous, self.env_steps,
                                               last=self.done)  # fmt: skip
        self.rows.append(row)
        return row

    def explore(self, obs: np.ndarray) -> tuple[np.ndarray, float]:
        """The action for ``obs`` (obs_dim,) and its sample's log-prob: in numpy where ``ikrl.sac.numpy_acting``
        mirrors the actor (far cheaper for one observation; the noise from the exploration stream), else
        through the actor's torch ``forward`` (the noise from its torch generator)."""
        if self.acts_in_numpy:
            return numpy_acting.explore(self.agent.actor, obs, self._explore_rng)
        with torch.inference_mode():
            action, log_prob = self.agent.actor(torch.from_numpy(obs).unsqueeze(0))
        return action[0].numpy(), float(log_prob)

    def _update(self, episode: int, index: int) -> None:
        stats = self.agent.update(self.buffer.sample(self.config.batch_size, ACTIVE).seed(0))
        self.updates += 1
        if not all(math.isfinite(value) for value in stats):
            raise non_finite_update("", stats, episode, index, self.updates)
        for i, value in enumerate(stats):
            self._stats_sum[i] += value


def train_sac(
    config: SACConfig,
    n_joints: int,
    seed: int,
    *,
    env_kwargs: dict[str, Any] | None = None,
    logger: MetricsLogger | None = None,
    progress: bool | None = None,
    make_actor: ActorFactory | None = None,
    checkpoint: str | Path | None = None,
    resume: str | Path | None = None,
    checkpoint_interval: int = 0,
    on_resume: Callable[[ResumeInfo], None] | None = None,
    learning_curve: LearningCurve | None = None,
) -> TrainingResult:
    """Train SAC on ``gymnasium.make("ikrl/PlanarArm-v0", n_joints=n_joints, **env_kwargs)``.

    ``logger.log_metrics(metrics, step=episode)`` is called once per episode (episodes count from 1;
    NaN metrics are left out). ``progress``: a tqdm bar on stderr (None: only when stderr is a TTY).
    ``make_actor`` builds another actor type (default :class:`GaussianActor`). ``checkpoint``: if
    given, the final checkpoint is written there (atomically) after the run succeeded.

    ``resume``: a resume-state file (see ``ikrl.sac.resume``). If it exists, the run continues
    from it (``on_resume`` gets a :class:`ikrl.resume.ResumeInfo` first; the restored history rows
    are replayed into ``logger``); a state of another run is refused. With
    ``checkpoint_interval`` > 0 the state is rewritten there every that many episodes. The caller
    deletes it (``ikrl.resume.discard``) once its outputs are written.
    A NaN or infinite loss, Q value, alpha, reward or action raises :class:`NonFiniteError`
    naming it and the episode (and update); nothing is written then.
    ``learning_curve``: evaluate the policy on the grid as it learns (``ikrl.sac.learning_curve``:
    two more history columns).
    """
    start = time.perf_counter()
    with torch_threads(config.torch_threads):
        trainer = SACTrainer(
            config, n_joints, seed, env_kwargs=env_kwargs, make_actor=make_actor, learning_curve=learning_curve
        )
        try:
            drive(trainer, [logger], description=f"SAC N={n_joints} seed={seed}", progress=progress, resume=resume,
                  checkpoint_interval=checkpoint_interval, on_resume=on_resume)  # fmt: skip
        finally:
            trainer.close()
    result = trainer.result(time.perf_counter() - start)
    if checkpoint is not None:
        result.save_checkpoint(checkpoint)
    return result
