"""The learning curve: a training run's policy evaluated on Table 6.1's grid as it learns.

With a :class:`LearningCurve` of ``every = k`` a trainer (``train_sac``, ``train_population``)
evaluates a seed's deterministic policy on the polar grid -- ``ikrl.evaluate.evaluate_policy``,
the protocol of Table 6.1 -- at the end of the first episode that passes each multiple of k
environment steps, after that episode's updates, and at the end of the run's last episode, and
writes the result into that episode's history row: ``grid_solved_ratio`` and
``grid_mean_min_distance`` (NaN in the other rows). So the curve's x is the row's ``env_steps`` (at
most one episode past the multiple of k), and every curve ends at the policy the run returns, even a
run whose episodes end early and never reach k steps (goal relabelling at N = 2 solves its targets
in a few steps: 5,000 episodes can stay under 50,000 steps).

Why it can sit inside training without changing it: the evaluation rolls the policy's mean out
to fixed targets from the zero pose in an environment of its own, so it draws nothing from the
run's random streams -- a run with a curve trains exactly as one without (a test checks the
weights and histories). The values live in the history rows, so ``history.csv``, MLflow's
per-episode metrics and the resume states carry them with no state of their own.

The grid is the evaluation grid, not targets of eq. 4.4: the curve is a measurement, drawn in
the figures, never used to choose anything (docs/findings.md, "Learning curves").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

from ikrl.evaluate import DEFAULT_GRID_SIZE, evaluate_policy
from ikrl.sac.policies import DeterministicPolicy
from ikrl.validation import require_int, require_known_keys

COLUMNS = ("grid_solved_ratio", "grid_mean_min_distance")
"""The history columns a learning curve fills."""


@dataclass(frozen=True)
class LearningCurve:
    """Evaluate on the ``grid_size`` x ``grid_size`` grid every ``every`` env steps, episodes of
    ``n_time_steps`` steps (None: the training episodes' length; the workflow passes the evaluation's)."""

    every: int
    grid_size: int = DEFAULT_GRID_SIZE
    n_time_steps: int | None = None

    def __post_init__(self) -> None:
        require_int("learning_curve.every", self.every, 1)
        require_int("learning_curve.grid_size", self.grid_size, 1)
        require_int("learning_curve.n_time_steps", self.n_time_steps, 1, allow_none=True)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> LearningCurve:
        values = require_known_keys("learning_curve", values, ("every", "grid_size", "n_time_steps"))
        if "every" not in values:
            raise ValueError("learning_curve needs 'every' (env steps between two evaluations)")
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def due(self, previous_env_steps: int, env_steps: int, last: bool = False) -> bool:
        """Whether an episode that ended at ``env_steps`` (the one before at ``previous_env_steps``)
        passed a multiple of ``every``, or is the run's ``last``."""
        return last or env_steps // self.every > previous_env_steps // self.every

    def columns(
        self, actor, n_joints: int, env_kwargs: Mapping[str, Any], previous: int, env_steps: int, last: bool = False
    ):
        """The row's curve columns: the grid evaluation of ``actor``'s mean if due, else NaN.

        ``actor``: an ``ikrl.sac.policies.Actor`` holding the seed's current weights; its train/eval
        mode is restored afterwards. ``env_kwargs``: the training environment's (its episode length
        is replaced by ``n_time_steps`` where set). ``last``: the row is the run's last episode."""
        if not self.due(previous, env_steps, last):
            return dict.fromkeys(COLUMNS, math.nan)
        training = actor.training
        try:
            evaluation = evaluate_policy(
                DeterministicPolicy(actor),
                n_joints,
                grid_size=self.grid_size,
                n_time_steps=int(self.n_time_steps or env_kwargs.get("n_time_steps", 400)),
                **{k: env_kwargs[k] for k in ("segment_length", "epsilon") if k in env_kwargs},
                env_kwargs={k: env_kwargs[k] for k in ("bonus", "normalize") if k in env_kwargs},
            )
        finally:
            actor.train(training)
        return {"grid_solved_ratio": evaluation.solved_ratio, "grid_mean_min_distance": evaluation.mean_min_distance}


def curve_identity(curve: LearningCurve | None) -> dict[str, Any]:
    """A trainer's identity entry for its curve (``ikrl.sac.resume`` checks identities): none without one,
    so resume states written before learning curves existed still fit runs without one."""
    return {} if curve is None else {"learning_curve": curve.to_dict()}
