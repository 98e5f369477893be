"""Resume states of long training jobs: what SAC and latent-model training share.

A training job that runs with a ``checkpoint_interval`` writes, every that many episodes (SAC)
or epochs (latent models), a *resume state* beside its outputs: ``resume.pt`` in the output
directory. It is not a declared Snakemake output on purpose: Snakemake deletes a job's declared
outputs before it reruns the job, and the resume state must survive exactly that. A rerun after
a kill (SIGTERM, SIGKILL, a preempted cluster job) continues from it; once the job's final
outputs are written it is deleted.

Beside it, ``resume.progress.json`` records the last finished episode / epoch (rewritten after
each one, a few bytes), so a resumed job can say how much of the killed attempt's work it redoes.

Everything here is written atomically (``ikrl.io.atomic_output``) and read with
``torch.load(weights_only=True)``: plain tensors, numbers, strings, lists and dicts only.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ikrl.io import atomic_output, load_weights_only

_log = logging.getLogger(__name__)

RESUME_FILENAME = "resume.pt"
PROGRESS_SUFFIX = ".progress.json"


def resume_path(out_dir: str | os.PathLike) -> Path:
    """Where a job whose outputs live in ``out_dir`` keeps its resume state."""
    return Path(out_dir) / RESUME_FILENAME


def progress_path(resume: str | os.PathLike) -> Path:
    resume = Path(resume)
    return resume.with_name(resume.stem + PROGRESS_SUFFIX)


@dataclass(frozen=True)
class ResumeInfo:
    """What a resumed job reports: where it continued and how much of the killed attempt it redoes.

    ``unit`` is "episode" (SAC) or "epoch" (latent models). ``completed``: episodes / epochs in the
    resume state (not redone). ``reached``: how far the killed attempt got (None if unknown);
    ``redone = reached - completed``.
    """

    path: Path
    unit: str
    completed: int
    reached: int | None

    @property
    def redone(self) -> int | None:
        return None if self.reached is None else max(self.reached - self.completed, 0)

    def describe(self) -> str:
        redone = "unknown" if self.redone is None else str(self.redone)
        reached = "" if self.reached is None else f"; the killed attempt had reached {self.unit} {self.reached}"
        return f"resuming from {self.path} after {self.unit} {self.completed}{reached}: {self.unit}s redone: {redone}"


# ------------------------------------------------------------------------------- RNG states


def rng_state(rng: np.random.Generator) -> dict[str, Any]:
    """A numpy Generator's bit-generator state: a dict of str and (big) ints, weights_only-loadable."""
    return dict(rng.bit_generator.state)


def set_rng_state(rng: np.random.Generator, state: Mapping[str, Any]) -> None:
    name = rng.bit_generator.state["bit_generator"]
    if state.get("bit_generator") != name:
        raise ValueError(f"RNG state of a {state.get('bit_generator')!r} bit generator, expected {name!r}")
    rng.bit_generator.state = dict(state)


# ------------------------------------------------------------------------------- files


def save_state(path: str | os.PathLike, payload: Mapping[str, Any]) -> Path:
    """Write a resume state atomically: a kill while writing leaves the previous one intact."""
    import torch

    with atomic_output(path) as tmp:
        with open(tmp, "wb") as handle:  # the same bytes for the same state, whatever the temporary name
            torch.save(dict(payload), handle)
    return Path(path)


def load_state_any(path: str | os.PathLike) -> dict[str, Any]:
    """Read a resume-state file of whatever format (a dict; empty if the file holds something else)."""
    data = load_weights_only(Path(path), "resume state")
    return data if isinstance(data, dict) else {}


def load_state(path: str | os.PathLike, fmt: str, version: int) -> dict[str, Any]:
    """Read a resume state of format ``fmt``; ValueError naming the file if it is not one."""
    path = Path(path)
    data = load_state_any(path)
    if data.get("format") != fmt:
        found = f"its format is {data['format']!r}" if "format" in data else f"no format {fmt!r} marker"
        raise ValueError(f"{path} is not a resume state of this job ({found}); delete it to start over")
    if data.get("format_version") != version:
        raise ValueError(
            f"resume state {path} has format version {data.get('format_version')!r}, this ikrl reads {version}; "
            "delete it to start over"
        )
    return data


def check_identity(path: Path, saved: Mapping[str, Any], current: Mapping[str, Any]) -> None:
    """Refuse a resume state written by another run (other config, N, seed, actor, dataset, ...)."""
    differing = sorted(k for k in set(saved) | set(current) if saved.get(k) != current.get(k))
    if differing:
        details = "; ".join(f"{k}: saved {saved.get(k)!r}, now {current.get(k)!r}" for k in differing)
        raise ValueError(
            f"resume state {path} belongs to another run (differs in {differing}: {_clip(details)}); "
            "delete it to start this run over"
        )


def write_progress(resume: str | os.PathLike, done: int) -> None:
    """Record that ``done`` episodes / epochs are finished (for the next attempt's ``redone``)."""
    target = progress_path(resume)
    with atomic_output(target) as tmp:
        tmp.write_text(json.dumps({"done": int(done), "pid": os.getpid()}))


def read_progress(resume: str | os.PathLike) -> int | None:
    try:
        return int(json.loads(progress_path(resume).read_text())["done"])
    except (OSError, ValueError, KeyError, TypeError):
        return None  # absent or unreadable: only the report of redone work suffers


def discard(resume: str | os.PathLike) -> None:
    """Delete a resume state and its progress file (after the job's outputs are written).

    Also the temporary files of a write that a SIGKILL cut short (``atomic_output`` names them
    ``.<name>.*.partial*``).
    """
    for path in (Path(resume), progress_path(resume)):
        path.unlink(missing_ok=True)
        for leftover in path.parent.glob(f".{path.name}.*.partial*"):
            leftover.unlink(missing_ok=True)


def _clip(text: str, limit: int = 600) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."
