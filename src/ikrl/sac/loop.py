"""What the single-seed trainer (``ikrl.sac.train``) and the population trainer (``ikrl.sac.population``) share.

* a seed's random streams and fresh agent (:func:`seeded_run`), so a seed draws the same in both;
* the history row of an episode (:func:`history_row`, 18 columns, see ``ikrl.sac.train``) and the
  running means over the last :data:`RUNNING_WINDOW` episodes (:class:`RunningMeans`);
* the non-finite guard's errors (``non_finite_*``, and :func:`history_row`'s checks): a NaN or infinite
  action, reward, update statistic, log-prob or alpha raises :class:`~ikrl.sac.agent.NonFiniteError`
  naming it, the episode and the step or update (and the seed, in a population);
* the driver (:func:`drive`): resume, replaying restored rows into the loggers, the progress bar, the
  periodic resume state and progress marks, one :class:`Trainer` ``advance()`` after the other;
* the runtime settings (:func:`runtime`, :func:`torch_threads`), the bootstrap flag the buffer stores
  (:func:`cuts_bootstrap`) and what a finished run returns (:class:`TrainingResult`).

A trainer declares its resume file's format and version (``RESUME_FORMAT``, ``RESUME_FORMAT_VERSION``);
``ikrl.sac.resume`` reads them from there.
"""

from __future__ import annotations

import contextlib
import math
import sys
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import gymnasium
import numpy as np
import pandas as pd
import torch

from ikrl.env import PlanarArmConfig
from ikrl.resume import ResumeInfo, write_progress
from ikrl.sac import resume as sac_resume
from ikrl.sac.agent import STATS, NonFiniteError, SACAgent
from ikrl.sac.checkpoint import save_checkpoint
from ikrl.sac.config import SACConfig
from ikrl.sac.policies import Actor, DeterministicPolicy, GaussianActor, TwinQ
from ikrl.tracking import MetricsLogger

ActorFactory = Callable[[int, int, SACConfig], Actor]
"""(obs_dim, n_joints, config) -> a fresh actor; called under the run's seeded torch RNG."""

RUNNING_WINDOW = 20

STAT_LABELS = {
    "q_value": "Q value",
    "td_target": "TD target",
    "critic_loss": "critic_loss",
    "log_prob": "log_prob (policy update)",
    "actor_loss": "actor_loss",
    "alpha_loss": "alpha_loss",
    "alpha": "alpha",
}
"""How the non-finite guard names each of ``ikrl.sac.agent.STATS``."""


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


def check_action_space(space: gymnasium.spaces.Box, n_joints: int) -> None:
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
    """``torch_threads(config.torch_threads)`` and, if ``config.flush_denormal``, denormals flushed to zero.

    On these tiny tensors torch's default of one thread per core costs far more in synchronisation
    than it gains, worst when the other cores are busy."""
    with torch_threads(config.torch_threads):
        if not config.flush_denormal:
            yield
            return
        torch.set_flush_denormal(True)
        try:
            yield
        finally:
            torch.set_flush_denormal(False)


# ---------------------------------------------------------------------- the non-finite guard


def non_finite_action(prefix: str, action: np.ndarray, episode: int, step: int, updates: int) -> NonFiniteError:
    """``prefix``: "" (one seed) or "seed S: " (a population), as in every message of the guard."""
    return NonFiniteError(
        f"{prefix}non-finite action {action} from the policy at episode {episode}, step {step} (after {updates} updates)"
    )


def non_finite_reward(prefix: str, reward: float, episode: int, step: int) -> NonFiniteError:
    return NonFiniteError(f"{prefix}non-finite reward {reward} at episode {episode}, step {step}")


def non_finite_update(prefix: str, stats: Sequence[float], episode: int, index: int, updates: int) -> NonFiniteError:
    """For an update whose statistics (in the order of ``STATS``) are not all finite: the first non-finite
    one (the likeliest cause), where (the update of the episode and of the run), then every non-finite one."""
    bad = [f"{STAT_LABELS[name]} = {value}" for name, value in zip(STATS, stats) if not math.isfinite(value)]
    first = next(name for name, value in zip(STATS, stats) if not math.isfinite(value))
    return NonFiniteError(
        f"{prefix}non-finite {STAT_LABELS[first]} at episode {episode}, update {index} of the episode "
        f"(update {updates} of the run): {', '.join(bad)}"
    )


# ---------------------------------------------------------------------- the history row


class RunningMeans:
    """The scores per step and lengths of the last :data:`RUNNING_WINDOW` episodes (the ``*_mean20`` columns)."""

    def __init__(self) -> None:
        self.score: deque[float] = deque(maxlen=RUNNING_WINDOW)
        self.length: deque[float] = deque(maxlen=RUNNING_WINDOW)

    def restore(self, rows: Sequence[Mapping[str, float]]) -> None:
        """The running means of a resumed run are not saved: they are the means of its last rows."""
        self.score.clear()
        self.length.clear()
        for row in rows[-RUNNING_WINDOW:]:
            self.score.append(row["score_per_step"])
            self.length.append(row["episode_length"])


def history_row(
    *,
    prefix: str,
    episode: int,
    env_steps: int,
    updates: int,
    length: int,
    total_reward: float,
    terminated: bool,
    distance: float,
    log_prob_sum: float,
    log_prob_count: int,
    stats_sum: Iterable[float],
    n_updates: int,
    alpha: float,
    running: RunningMeans,
) -> dict[str, float]:
    """One episode's history row (see ``ikrl.sac.train``) from what the episode accumulated; checks its
    log-prob and alpha (``prefix`` starts the error's message: "" or "seed S: ") and adds it to ``running``."""
    log_prob = log_prob_sum / log_prob_count if log_prob_count else math.nan
    if log_prob_count and not math.isfinite(log_prob):
        raise NonFiniteError(f"{prefix}non-finite log_prob {log_prob} of the sampled actions at episode {episode}")
    means = [float(total) / n_updates for total in stats_sum] if n_updates else [math.nan] * len(STATS)
    stats = dict(zip(STATS, means))
    if not math.isfinite(alpha):
        raise NonFiniteError(f"{prefix}non-finite alpha {alpha} at the end of episode {episode}")
    score = total_reward / length
    running.score.append(score)
    running.length.append(length)
    return {
        "episode": episode,
        "env_steps": env_steps,
        "updates": updates,
        "episode_length": length,
        "return": total_reward,
        "score_per_step": score,
        "success": float(terminated),
        "final_distance": distance,
        "log_prob": log_prob,
        "alpha": alpha,
        "critic_loss": stats["critic_loss"],
        "actor_loss": stats["actor_loss"],
        "alpha_loss": stats["alpha_loss"],
        "q_value": stats["q_value"],
        "td_target": stats["td_target"],
        "n_updates": n_updates,
        "score_per_step_mean20": float(np.mean(running.score)),
        "episode_length_mean20": float(np.mean(running.length)),
    }


def metrics_for_logger(row: Mapping[str, float]) -> dict[str, float]:
    """A history row as a logger's metrics: without the episode (the step) and the NaN columns."""
    return {k: float(v) for k, v in row.items() if k != "episode" and math.isfinite(v)}


# ---------------------------------------------------------------------- the driver


class Trainer(sac_resume.Resumable, Protocol):
    """What :func:`drive` needs of a trainer (``SACTrainer``, ``PopulationTrainer``), besides being resumable."""

    config: SACConfig

    @property
    def done(self) -> bool: ...

    @property
    def completed(self) -> int:
        """Episodes finished by every seed (the slowest seed's)."""

    def rows_by_seed(self) -> list[list[dict[str, float]]]: ...

    def advance(self) -> list[tuple[int, dict[str, float]]]:
        """Play on; the (seed index, history row) of every episode that ended, in order."""


def drive(
    trainer: Trainer,
    loggers: Sequence[MetricsLogger | None],
    *,
    description: str,
    progress: bool | None = None,
    resume: str | Path | None = None,
    checkpoint_interval: int = 0,
    on_resume: Callable[[ResumeInfo], None] | None = None,
) -> None:
    """Run ``trainer`` until it is done; ``loggers[s]`` gets seed s's history rows (``log_metrics(row, step=episode)``).

    ``resume``: a resume-state file (``ikrl.sac.resume``). If it exists the run continues from it
    (``on_resume`` gets its :class:`ikrl.resume.ResumeInfo` first; the restored rows are replayed into
    the loggers, so a new run's metrics cover the whole history); with ``checkpoint_interval`` > 0 it is
    rewritten whenever the slowest seed passes a multiple of that many episodes. ``progress``: a tqdm bar
    on stderr (None: only when stderr is a TTY)."""
    if resume is not None and Path(resume).exists():
        info = sac_resume.load(trainer, resume)
        if on_resume is not None:
            on_resume(info)
        for logger, rows in zip(loggers, trainer.rows_by_seed(), strict=True):
            if logger is not None:
                for row in rows:  # a row's counts are ints (its values are typed float)
                    logger.log_metrics(metrics_for_logger(row), step=int(row["episode"]))
    reported = trainer.completed
    saved_mark = reported // checkpoint_interval if checkpoint_interval > 0 else 0
    bar = None
    if progress if progress is not None else sys.stderr.isatty():
        from tqdm.auto import tqdm

        bar = tqdm(total=trainer.config.n_episodes * len(loggers), initial=int(np.sum(trainer.episode)),
                   desc=description, unit="ep", file=sys.stderr)  # fmt: skip
    try:
        while not trainer.done:
            ended = trainer.advance()
            # the state and the progress mark first: a logger that fails then finds the episodes saved
            completed = trainer.completed
            if resume is not None and checkpoint_interval > 0 and completed > reported:
                if completed // checkpoint_interval > saved_mark and not trainer.done:
                    saved_mark = completed // checkpoint_interval
                    sac_resume.save(trainer, resume)
                write_progress(resume, completed)
                reported = completed
            for s, row in ended:
                logger = loggers[s]
                if logger is not None:
                    logger.log_metrics(metrics_for_logger(row), step=int(row["episode"]))
                if bar is not None:
                    bar.update(1)
                    if row["episode"] % 10 == 0:
                        score, length = row["score_per_step_mean20"], row["episode_length_mean20"]
                        bar.set_postfix(score=f"{score:.3f}", length=f"{length:.0f}")
    finally:
        if bar is not None:
            bar.close()
