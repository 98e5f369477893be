"""Resume states of SAC runs (see ``ikrl.resume``): a trainer's state in a file, and back.

A resume file is ``{"format", "format_version", "identity", **trainer.state_dict()}``: the format
marker and version say which trainer wrote it and in which layout (each trainer declares its own,
``RESUME_FORMAT`` and ``RESUME_FORMAT_VERSION``: ``"ikrl.sac.resume"`` for
:class:`ikrl.sac.train.SACTrainer`, ``"ikrl.sac.population.resume"`` for
:class:`ikrl.sac.population.PopulationTrainer`), the identity
(``trainer.identity()``: ``SACConfig``, N, seed(s), actor type, environment settings) which run.
What a state holds is the trainer's business (its ``state_dict`` / ``load_state_dict``): the
agents, replay buffers, every random generator, the counters and history rows, and for a
population the episodes in progress. Everything is saved, so a resumed run makes the same draws in
the same order as an uninterrupted one: same final weights and history, bit for bit
(``tests/test_faults.py``, ``tests/test_population.py`` check it).

:func:`load` refuses a file of another format or format version, or of another run (naming the
file and what differs), and a state that does not fit the trainer. A ``SACConfig`` field added after a state
was written counts at its default there: a new field's default keeps the behaviour the older code had
(CONTRIBUTING, "Adding a SAC hyperparameter"), so a run upgraded mid-way resumes instead of starting over.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, ClassVar, Protocol

import numpy as np

from ikrl import resume as common
from ikrl.sac.config import SACConfig


class Resumable(Protocol):
    """What a trainer gives to be saved and restored."""

    RESUME_FORMAT: ClassVar[str]  # the format marker of its files
    RESUME_FORMAT_VERSION: ClassVar[int]  # bumped when its state_dict changes shape: an older file is refused
    episode: Any  # episodes finished: an int, or one per seed

    def identity(self) -> dict[str, Any]: ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


def payload(trainer: Resumable) -> dict[str, Any]:
    """What :func:`save` writes: the format marker, the run's identity and the trainer's state."""
    return {
        "format": trainer.RESUME_FORMAT,
        "format_version": trainer.RESUME_FORMAT_VERSION,
        "identity": trainer.identity(),
        **trainer.state_dict(),
    }


def save(trainer: Resumable, path: str | os.PathLike) -> Path:
    """Write the trainer's resume state atomically (call between episodes / rounds)."""
    return common.save_state(path, payload(trainer))


def saved_identity(data: dict[str, Any]) -> dict[str, Any]:
    """A state's identity with its ``SACConfig`` as this code reads it: fields it lacks at their defaults."""
    identity = dict(data.get("identity", {}))
    config = identity.get("config")
    if isinstance(config, dict):
        try:
            identity["config"] = SACConfig.from_dict(config).to_dict()
        except (TypeError, ValueError):  # an unknown key (a newer ikrl's field) or a bad value: compared as saved
            pass
    return identity


def load(trainer: Resumable, path: str | os.PathLike) -> common.ResumeInfo:
    """Put a freshly built trainer into the state saved at ``path``; refuse another run's state.

    ``ResumeInfo.completed``: the episodes done (a population's: those of its slowest seed)."""
    path = Path(path)
    data = common.load_state(path, trainer.RESUME_FORMAT, trainer.RESUME_FORMAT_VERSION)
    common.check_identity(path, saved_identity(data), trainer.identity())
    try:
        trainer.load_state_dict(data)
    except (KeyError, TypeError, ValueError, RuntimeError, AttributeError) as error:
        raise ValueError(f"resume state {path} does not restore this run: {type(error).__name__}: {error}") from error
    return common.ResumeInfo(path, "episode", int(np.min(trainer.episode)), common.read_progress(path))
