"""The SAC training loop: one environment, one epoch = one episode (thesis Alg. 1).

``train_sac(config, n_joints, seed)`` runs ``config.n_episodes`` episodes (or stops at
``config.max_env_steps``) and returns a :class:`TrainingResult` with the agent and the
per-episode history. The loop lives in :class:`SACTrainer` (state + ``run_episode``) so that
periodic checkpoints and resumption can be added around it without touching the episode logic.

Per episode the history (and the logger, one ``log_metrics`` call) gets: ``score_per_step``
(mean reward per step), ``episode_length``, ``success``, ``return``, ``final_distance``,
``log_prob`` (mean log pi of the actions sampled in the episode), ``alpha`` (at the episode's
end), the means over the episode's updates of ``critic_loss``, ``actor_loss``, ``alpha_loss``,
``q_value``, ``td_target`` (NaN in the history and left out of the logger when no update ran),
``n_updates``, the cumulative ``env_steps`` and ``updates``, and the running means over the last
20 episodes ``score_per_step_mean20`` and ``episode_length_mean20`` (as the thesis plots them).

Reproducibility: the run's seed spawns (numpy ``SeedSequence``) the env's reset seed, the replay
buffer's generator, the random-action generator, the exploration-noise generator (acting, see
``Actor.explore``), the network initialisation seed (under ``torch.random.fork_rng``, so the
caller's global torch RNG is untouched) and a ``torch.Generator`` for the policy's sampling noise
in the updates. Same config + seed -> the same history on one machine.
"""

from __future__ import annotations

import contextlib
import math
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import pandas as pd
import torch

import ikrl
from ikrl import resume as common
from ikrl.env import PlanarArmConfig
from ikrl.resume import ResumeInfo, write_progress
from ikrl.sac import resume as sac_resume
from ikrl.sac.agent import STATS, NonFiniteError, SACAgent
from ikrl.sac.buffer import ReplayBuffer
from ikrl.sac.checkpoint import plain_data
from ikrl.sac.config import SACConfig
from ikrl.sac.learning_curve import LearningCurve, curve_identity
from ikrl.sac.policies import Actor, DeterministicPolicy, GaussianActor, TwinQ
from ikrl.sac.relabel import Relabeller
from ikrl.tracking import MetricsLogger

ActorFactory = Callable[[int, int, SACConfig], Actor]
"""(obs_dim, n_joints, config) -> a fresh actor; called under the run's seeded torch RNG."""

RUNNING_WINDOW = 20

_STAT_LABELS = {
    "q_value": "Q value",
    "td_target": "TD target",
    "critic_loss": "critic_loss",
    "log_prob": "log_prob (policy update)",
    "actor_loss": "actor_loss",
    "alpha_loss": "alpha_loss",
    "alpha": "alpha",
}


@dataclass
class TrainingResult:
    """What a finished run returns: the agent, its per-episode history and where it came from."""

    agent: SACAgent
    history: pd.DataFrame
    config: SACConfig
    n_joints: int
    seed: int
    episodes: int
    env_steps: int
    updates: int
    wall_seconds: float
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    def save_checkpoint(self, path: str | Path, variant: str | None = None) -> Path:
        """Write the final agent with its config and provenance (see ``ikrl.sac.checkpoint``);
        ``variant``: the ``ikrl.variants`` name it was trained as."""
        from ikrl.sac.checkpoint import save_checkpoint

        return save_checkpoint(
            path,
            self.agent,
            seed=self.seed,
            episodes_trained=self.episodes,
            env_steps=self.env_steps,
            updates=self.updates,
            env_kwargs=self.env_kwargs,
            variant=variant,
        )

    def policy(self) -> DeterministicPolicy:
        """The deterministic policy, obs batch (B, 4+N) -> actions (B, N), for ``evaluate_policy``."""
        return DeterministicPolicy(self.agent.actor)


def _check_action_space(space: gymnasium.spaces.Box, n_joints: int) -> None:
    if space.shape != (n_joints,) or not (np.all(space.low == -1.0) and np.all(space.high == 1.0)):
        raise ValueError(
            f"SAC's tanh policy acts in [-1, 1]^{n_joints}, but the environment's action space is {space}; "
            "use the 'strategic' mode with action_min=-1, action_max=1, or rescale_actions=True"
        )


@dataclass
class SeededRun:
    """What one seed's run draws from, and its freshly initialised agent (see :func:`seeded_run`)."""

    env_seed: int
    buffer_rng: np.random.Generator
    random_rng: np.random.Generator
    explore_rng: np.random.Generator
    generator: torch.Generator
    agent: SACAgent


def seeded_run(
    seed: int,
    config: SACConfig,
    obs_dim: int,
    n_joints: int,
    make_actor: ActorFactory | None = None,
    env_config: PlanarArmConfig | None = None,
) -> SeededRun:
    """The streams of one seed's run, spawned from it (``SeedSequence(seed).spawn(6)``), and its agent,
    initialised under the init stream (the caller's global torch RNG untouched). One function for the
    single-seed trainer and every member of a population, so a seed draws the same in both.
    ``env_config``: the arm, for critics with kinematic features (``SACConfig.critic_features``)."""
    env_ss, buffer_ss, random_ss, init_ss, noise_ss, explore_ss = np.random.SeedSequence(seed).spawn(6)
    make_actor = make_actor or GaussianActor.from_config
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(init_ss.generate_state(1, dtype=np.uint64)[0]))
        actor = make_actor(obs_dim, n_joints, config)
        critic = TwinQ.from_config(obs_dim, n_joints, config, env_config)
    if not isinstance(actor, Actor) or actor.action_dim != n_joints or actor.obs_dim != obs_dim:
        raise ValueError(f"make_actor must return an Actor for obs {obs_dim} -> {n_joints} actions")
    generator = torch.Generator().manual_seed(int(noise_ss.generate_state(1, dtype=np.uint64)[0]))
    actor.set_generator(generator)
    return SeededRun(
        env_seed=int(env_ss.generate_state(1)[0]),
        buffer_rng=np.random.default_rng(buffer_ss),
        random_rng=np.random.default_rng(random_ss),
        explore_rng=np.random.default_rng(explore_ss),
        generator=generator,
        agent=SACAgent(actor, critic, config),
    )


class SACTrainer:
    """The state of one training run and its episode step; ``train_sac`` drives it."""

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
        _check_action_space(self.env.action_space, self.n_joints)
        obs_dim = int(self.env.observation_space.shape[0])

        run = seeded_run(self.seed, config, obs_dim, self.n_joints, make_actor, self.env.unwrapped.config)
        self._env_seed, self._random_rng, self._explore_rng = run.env_seed, run.random_rng, run.explore_rng
        self.generator, self.agent = run.generator, run.agent
        relabeller = None
        if config.relabel is not None:
            relabeller = Relabeller(
                config.relabel, self.env.unwrapped.config, 1, config.buffer_size, obs_dim, self.n_joints
            )
        self.buffer = ReplayBuffer(config.buffer_size, obs_dim, self.n_joints, run.buffer_rng, relabeller)

        self.episode = 0  # episodes finished
        self.env_steps = 0
        self.updates = 0
        self.rows: list[dict[str, float]] = []
        self._recent_score: deque[float] = deque(maxlen=RUNNING_WINDOW)
        self._recent_length: deque[float] = deque(maxlen=RUNNING_WINDOW)

    @property
    def done(self) -> bool:
        limit = self.config.max_env_steps
        return self.episode >= self.config.n_episodes or (limit is not None and self.env_steps >= limit)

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

        ``agent`` (``SACAgent.state_dict``), ``buffer`` (its filled rows, write position, size and
        sampling generator), ``relabel`` (the relabeller's episode index, with ``SACConfig.relabel``
        only), ``rngs`` (random actions, exploration noise, the environment's targets, the torch
        generator of the policy's sampling noise), ``counters`` (episodes, env steps, updates) and
        the history ``rows``. Plain tensors and containers, so ``torch.load(weights_only=True)``
        reads it. As with torch's ``state_dict`` its tensors may share memory with the trainer:
        save or deep-copy it before the trainer goes on.
        """
        buffer = self.buffer
        state = {
            "agent": self.agent.state_dict(),
            "buffer": {
                "rows": torch.from_numpy(buffer.data[: buffer.size].copy()),  # the unfilled rest is zeros
                "position": buffer.position,
                "size": buffer.size,
                "rng": common.rng_state(buffer.rng),
            },
            "rngs": {
                "random_action": common.rng_state(self._random_rng),
                "explore": common.rng_state(self._explore_rng),
                "env": common.rng_state(self.env.unwrapped.np_random),
                "torch": self.generator.get_state(),
            },
            "counters": {"episode": self.episode, "env_steps": self.env_steps, "updates": self.updates},
            "rows": [dict(row) for row in self.rows],
        }
        if buffer.relabeller is not None:
            state["relabel"] = buffer.relabeller.index.state_dict(np.array([buffer.size]))
        return state

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Put this trainer (of the same run: config, N, seed, actor) into ``state`` (from :meth:`state_dict`).

        KeyError, TypeError, ValueError or RuntimeError where ``state`` does not fit this trainer."""
        self.agent.load_state_dict(state["agent"])
        buffer, saved = self.buffer, state["buffer"]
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
            buffer.relabeller.index.load_state_dict(state["relabel"])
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
        # the running means are not saved: they are the means of the last rows
        self._recent_score.clear()
        self._recent_length.clear()
        for row in self.rows[-RUNNING_WINDOW:]:
            self._recent_score.append(row["score_per_step"])
            self._recent_length.append(row["episode_length"])

    @property
    def history(self) -> pd.DataFrame:
        return pd.DataFrame(self.rows)

    def close(self) -> None:
        self.env.close()

    # ------------------------------------------------------------------ one episode

    def run_episode(self) -> dict[str, float]:
        """Play one episode (sampled actions), updating by the schedule; returns its history row.

        Runs under the config's runtime settings (``torch_threads``, ``flush_denormal``), restored
        afterwards: on these tiny tensors torch's default of one thread per core costs far more in
        synchronisation than it gains, worst when the other cores are busy.
        """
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
                action, log_prob = actor.explore(obs, self._explore_rng)
                if config.exploration == "mean":  # the thesis code's acting (docs/thesis.md §8.2), for the ablation
                    with torch.inference_mode():
                        action = actor.deterministic(torch.from_numpy(obs).unsqueeze(0))[0].numpy()
                log_prob_sum += log_prob
                log_prob_count += 1
                if not np.isfinite(action).all():
                    raise NonFiniteError(
                        f"non-finite action {action} from the policy at episode {episode}, step {length + 1} "
                        f"(after {self.updates} updates)"
                    )
            next_obs, reward, terminated, truncated, info = self.env.step(action)
            if not math.isfinite(reward):
                raise NonFiniteError(f"non-finite reward {reward} at episode {episode}, step {length + 1}")
            buffer.add(obs, action, reward, next_obs, cuts_bootstrap(config, terminated, truncated))
            obs = next_obs
            total_reward += reward
            length += 1
            self.env_steps += 1
            if step_schedule and self.env_steps % config.update_every == 0 and len(buffer) > config.start_buffer_size:
                for _ in range(config.gradient_steps):
                    n_updates += 1
                    self._update(episode, n_updates)
            if terminated or truncated or self.env_steps >= limit:
                break
        buffer.end_episode()
        if not step_schedule and len(buffer) > config.start_buffer_size:
            for _ in range(config.train_iterations):
                n_updates += 1
                self._update(episode, n_updates)

        log_prob = log_prob_sum / log_prob_count if log_prob_count else math.nan
        if log_prob_count and not math.isfinite(log_prob):
            raise NonFiniteError(f"non-finite log_prob {log_prob} of the sampled actions at episode {episode}")
        means = [total / n_updates for total in self._stats_sum] if n_updates else [math.nan] * len(STATS)
        stats = dict(zip(STATS, means))
        alpha = agent.alpha
        if not math.isfinite(alpha):
            raise NonFiniteError(f"non-finite alpha {alpha} at the end of episode {episode}")
        score = total_reward / length
        self._recent_score.append(score)
        self._recent_length.append(length)
        self.episode = episode
        row = {
            "episode": episode,
            "env_steps": self.env_steps,
            "updates": self.updates,
            "episode_length": length,
            "return": total_reward,
            "score_per_step": score,
            "success": float(terminated),
            "final_distance": float(info["distance"]),
            "log_prob": log_prob,
            "alpha": alpha,
            "critic_loss": stats["critic_loss"],
            "actor_loss": stats["actor_loss"],
            "alpha_loss": stats["alpha_loss"],
            "q_value": stats["q_value"],
            "td_target": stats["td_target"],
            "n_updates": n_updates,
            "score_per_step_mean20": float(np.mean(self._recent_score)),
            "episode_length_mean20": float(np.mean(self._recent_length)),
        }
        if self.learning_curve is not None:
            previous = self.rows[-1]["env_steps"] if self.rows else 0
            row |= self.learning_curve.columns(actor, self.n_joints, self.env_kwargs, previous, self.env_steps)
        self.rows.append(row)
        return row

    def _update(self, episode: int, index: int) -> None:
        stats = self.agent.update(self.buffer.sample(self.config.batch_size))
        self.updates += 1
        for i, value in enumerate(stats):
            if not math.isfinite(value):
                bad = [f"{_STAT_LABELS[name]} = {v}" for name, v in zip(STATS, stats) if not math.isfinite(v)]
                names = ", ".join(bad)
                raise NonFiniteError(
                    f"non-finite {_STAT_LABELS[STATS[i]]} at episode {episode}, update {index} of the episode "
                    f"(update {self.updates} of the run): {names}"
                )
            self._stats_sum[i] += value


def cuts_bootstrap(config: SACConfig, terminated, truncated):
    """What the buffer stores in its ``terminated`` column, the flag that cuts the bootstrap (eq. 3.21):
    ``terminated``, or with ``bootstrap_mask="thesis_done"`` the thesis code's ``not done`` (docs/thesis.md §8.1:
    only transitions that end the episode bootstrap). Scalars or numpy arrays."""
    if config.bootstrap_mask == "terminated":
        return terminated
    return ~(np.asarray(terminated) | np.asarray(truncated))


@contextlib.contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Run with ``torch.set_num_threads(n)`` (None: leave it), restoring the previous value."""
    if n is None:
        yield
        return
    previous = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


@contextlib.contextmanager
def runtime(config: SACConfig) -> Iterator[None]:
    """``torch_threads(config.torch_threads)`` and, if ``config.flush_denormal``, denormals flushed to zero."""
    with torch_threads(config.torch_threads):
        if not config.flush_denormal:
            yield
            return
        torch.set_flush_denormal(True)
        try:
            yield
        finally:
            torch.set_flush_denormal(False)


def _metrics_for_logger(row: dict[str, float]) -> dict[str, float]:
    return {k: float(v) for k, v in row.items() if k != "episode" and math.isfinite(v)}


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
    if progress is None:
        progress = sys.stderr.isatty()
    start = time.perf_counter()
    with torch_threads(config.torch_threads):
        trainer = SACTrainer(
            config, n_joints, seed, env_kwargs=env_kwargs, make_actor=make_actor, learning_curve=learning_curve
        )
        bar = None
        try:
            if resume is not None and Path(resume).exists():
                info = sac_resume.load(trainer, resume)
                if on_resume is not None:
                    on_resume(info)
                if logger is not None:  # the new run's metrics cover the whole history
                    for row in trainer.rows:
                        logger.log_metrics(_metrics_for_logger(row), step=row["episode"])
            if progress:
                from tqdm.auto import tqdm

                bar = tqdm(total=config.n_episodes, initial=trainer.episode, desc=f"SAC N={n_joints} seed={seed}",
                           unit="ep", file=sys.stderr)  # fmt: skip
            while not trainer.done:
                row = trainer.run_episode()
                if resume is not None and checkpoint_interval > 0:
                    if trainer.episode % checkpoint_interval == 0 and not trainer.done:
                        sac_resume.save(trainer, resume)
                    write_progress(resume, trainer.episode)
                if logger is not None:
                    logger.log_metrics(_metrics_for_logger(row), step=row["episode"])
                if bar is not None:
                    bar.update(1)
                    if row["episode"] % 10 == 0:
                        score, length = row["score_per_step_mean20"], row["episode_length_mean20"]
                        bar.set_postfix(score=f"{score:.3f}", length=f"{length:.0f}")
        finally:
            if bar is not None:
                bar.close()
            trainer.close()
    result = TrainingResult(
        agent=trainer.agent,
        history=trainer.history,
        config=config,
        n_joints=trainer.n_joints,
        seed=trainer.seed,
        episodes=trainer.episode,
        env_steps=trainer.env_steps,
        updates=trainer.updates,
        wall_seconds=time.perf_counter() - start,
        env_kwargs=trainer.env_kwargs,
    )
    if checkpoint is not None:
        result.save_checkpoint(checkpoint)
    return result
