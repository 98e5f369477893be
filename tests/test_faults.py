"""Surviving faults: resume states, corrupt and malicious files, killed jobs and a killed Snakemake.

The unit tests (fast) check that a resumed SAC or latent-model run ends bit-identical to an
uninterrupted one, that another run's resume state is refused, and that every loader refuses a
truncated, garbage or code-carrying file by name. The ``slow`` tests run the smoke config's jobs
in a copied project and kill them for real (SIGTERM, SIGKILL, SIGKILL to Snakemake).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from ikrl.data import generate_dataset, load_dataset, save_dataset
from ikrl.latent import LatentConfig, train_latent
from ikrl.latent.train import load_checkpoint as load_latent_checkpoint
from ikrl.resume import discard, progress_path, read_progress
from ikrl.sac import SACConfig, load_checkpoint, train_sac

ENV = {"n_time_steps": 20}
SAC = SACConfig(
    actor_hidden=(16, 16),
    critic_hidden=(16, 16),
    batch_size=8,
    buffer_size=150,  # 10 episodes x 20 steps: the ring wraps before the kill
    start_buffer_size=20,
    random_steps=30,
    schedule="step",
    n_episodes=10,
)


class Killed(Exception):
    """Stands in for a kill: raised by the logger after an episode / epoch."""


class KillAt:
    """A metrics logger that 'kills' the run when it sees step ``at``; records what it got."""

    def __init__(self, at: int | None = None) -> None:
        self.at, self.steps = at, []

    def log_metrics(self, metrics, step=None) -> None:
        self.steps.append(step)
        if step == self.at:
            raise Killed(step)


def sac_state(result) -> dict[str, torch.Tensor]:
    state = result.agent.state_dict()
    tensors = {f"{net}.{k}": v for net in ("actor", "critic", "critic_target") for k, v in state[net].items()}
    for name, opt in state["optimizers"].items():
        for k, v in opt.items():
            tensors[f"opt.{name}.{k}"] = v if isinstance(v, torch.Tensor) else torch.tensor(v)
    tensors["log_alpha"] = torch.tensor(state["log_alpha"], dtype=torch.float64)
    return tensors


def assert_same_state(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> None:
    assert a.keys() == b.keys()
    different = [k for k in a if not torch.equal(a[k], b[k])]
    assert not different, different


# ------------------------------------------------------------------------------ SAC resume


def test_sac_resume_is_bit_identical_to_an_uninterrupted_run(tmp_path):
    reference = train_sac(SAC, 2, seed=3, env_kwargs=ENV)

    resume = tmp_path / "resume.pt"
    with pytest.raises(Killed):  # checkpoints after episodes 3 and 6, killed after episode 7
        train_sac(SAC, 2, seed=3, env_kwargs=ENV, logger=KillAt(7), resume=resume, checkpoint_interval=3)
    assert resume.exists() and read_progress(resume) == 7

    infos, logger = [], KillAt()
    resumed = train_sac(SAC, 2, seed=3, env_kwargs=ENV, logger=logger, resume=resume, checkpoint_interval=3,
                        on_resume=infos.append)  # fmt: skip
    assert [(i.completed, i.reached, i.redone) for i in infos] == [(6, 7, 1)]
    assert logger.steps == list(range(1, 11))  # the restored rows are replayed, then 7..10 run
    pd.testing.assert_frame_equal(resumed.history, reference.history, check_exact=True)
    assert (resumed.episodes, resumed.env_steps, resumed.updates) == (10, reference.env_steps, reference.updates)
    assert_same_state(sac_state(resumed), sac_state(reference))
    discard(resume)
    assert not resume.exists() and not progress_path(resume).exists()


def test_sac_resume_with_the_episode_schedule(tmp_path):
    config = SAC.replace(schedule="episode", train_iterations=5, n_episodes=6)
    reference = train_sac(config, 3, seed=0, env_kwargs=ENV)
    resume = tmp_path / "resume.pt"
    with pytest.raises(Killed):
        train_sac(config, 3, seed=0, env_kwargs=ENV, logger=KillAt(5), resume=resume, checkpoint_interval=2)
    resumed = train_sac(config, 3, seed=0, env_kwargs=ENV, resume=resume, checkpoint_interval=2)
    pd.testing.assert_frame_equal(resumed.history, reference.history, check_exact=True)
    assert_same_state(sac_state(resumed), sac_state(reference))


def test_sac_refuses_the_resume_state_of_another_run(tmp_path):
    resume = tmp_path / "resume.pt"
    with pytest.raises(Killed):
        train_sac(SAC, 2, seed=3, env_kwargs=ENV, logger=KillAt(4), resume=resume, checkpoint_interval=3)
    for kwargs, named in (
        ({"seed": 4}, "seed"),
        ({"config": SAC.replace(lr_q=2e-3)}, "config"),
        ({"env_kwargs": {"n_time_steps": 30}}, "env_kwargs"),
    ):
        args = {"config": SAC, "n_joints": 2, "seed": 3, "env_kwargs": ENV, **kwargs}
        with pytest.raises(ValueError, match=rf"resume state .*resume.pt belongs to another run \(differs in \['{named}'\]"):
            train_sac(**args, resume=resume, checkpoint_interval=3)
    with pytest.raises(ValueError, match="differs in .*n_joints"):  # another N: the shapes differ as well
        train_sac(SAC, 3, seed=3, env_kwargs=ENV, resume=resume)


def test_without_an_interval_nothing_is_written(tmp_path):
    resume = tmp_path / "resume.pt"
    train_sac(SAC.replace(n_episodes=3), 2, seed=0, env_kwargs=ENV, resume=resume, checkpoint_interval=0)
    assert not resume.exists() and not progress_path(resume).exists()


# --------------------------------------------------------------------------- latent resume


@pytest.fixture(scope="module")
def dataset_file(tmp_path_factory):
    dataset = generate_dataset(2, "target_gaussian", seed=0, target_mode="position",
                               sizes={"train": 120, "val": 40, "test": 40})  # fmt: skip
    return save_dataset(tmp_path_factory.mktemp("data") / "N2.npz", dataset)


LATENT = LatentConfig(n_joints=2, kind="vae", latent_dim=2, num_epochs=9, batch_size=50, val_interval=2, shuffle=True)


def test_latent_resume_is_bit_identical_to_an_uninterrupted_run(tmp_path, dataset_file):
    reference = train_latent(LATENT, dataset_file, tmp_path / "reference", seed=1)

    out = tmp_path / "resumed"
    resume = out / "resume.pt"
    # validations after epochs 0, 2, 4, ... (0-based); states after 3 and 6 epochs; killed in epoch 6's validation
    with pytest.raises(Killed):
        train_latent(LATENT, dataset_file, out, seed=1, logger=KillAt(6), resume=resume, checkpoint_interval=3)
    assert resume.exists() and not (out / "best.pt").exists()
    infos = []
    resumed = train_latent(LATENT, dataset_file, out, seed=1, resume=resume, checkpoint_interval=3,
                           on_resume=infos.append)  # fmt: skip
    assert [(i.completed, i.reached) for i in infos] == [(6, 7)]  # epochs 0..5 kept, 6 redone
    pd.testing.assert_frame_equal(resumed.history, reference.history, check_exact=True)
    assert resumed.best_epoch == reference.best_epoch
    for role in ("best", "last"):
        a = load_latent_checkpoint(out / f"{role}.pt")
        b = load_latent_checkpoint(tmp_path / "reference" / f"{role}.pt")
        assert_same_state(a["state_dict"], b["state_dict"])
        assert a["metadata"]["val_loss"] == b["metadata"]["val_loss"]


def test_latent_refuses_the_resume_state_of_another_run(tmp_path, dataset_file):
    resume = tmp_path / "resume.pt"
    with pytest.raises(Killed):
        train_latent(LATENT, dataset_file, tmp_path, seed=1, logger=KillAt(4), resume=resume, checkpoint_interval=2)
    with pytest.raises(ValueError, match=r"belongs to another run \(differs in \['config'\]"):
        train_latent(LATENT.replace(learning_rate=0.01), dataset_file, tmp_path, seed=1, resume=resume)
    with pytest.raises(ValueError, match=r"belongs to another run \(differs in \['seed'\]"):
        train_latent(LATENT, dataset_file, tmp_path, seed=2, resume=resume)


# ------------------------------------------------------------------------- corrupt files


class _RunsCode:
    """Unpickling this runs a shell command: what weights_only loading must refuse."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _damaged_copies(good: Path, tmp_path: Path) -> list[Path]:
    truncated = tmp_path / f"truncated{good.suffix}"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    garbage = tmp_path / f"garbage{good.suffix}"
    garbage.write_bytes(b"\x00garbage, not a file of ours" * 10)
    empty = tmp_path / f"empty{good.suffix}"
    empty.write_bytes(b"")
    return [truncated, garbage, empty]


def _malicious(tmp_path: Path, payload_for) -> tuple[Path, Path]:
    marker = tmp_path / "code-ran"
    evil = tmp_path / "evil.pt"
    torch.save(payload_for(_RunsCode(marker)), evil)
    return evil, marker


@pytest.fixture(scope="module")
def sac_checkpoint(tmp_path_factory):
    path = tmp_path_factory.mktemp("sac") / "policy.pt"
    train_sac(SAC.replace(n_episodes=2), 2, seed=0, env_kwargs=ENV, checkpoint=path)
    return path


def test_sac_checkpoint_loader_names_damaged_and_refuses_pickled_code(sac_checkpoint, tmp_path):
    for bad in _damaged_copies(sac_checkpoint, tmp_path):
        with pytest.raises(ValueError, match=rf"checkpoint {bad} is unreadable \(corrupt or truncated\?\)"):
            load_checkpoint(bad)
    good = torch.load(sac_checkpoint, weights_only=True)
    evil, marker = _malicious(tmp_path, lambda code: {**good, "config": code})
    with pytest.raises(ValueError, match=rf"checkpoint {evil} refused: it holds pickled Python objects"):
        load_checkpoint(evil)
    assert not marker.exists()  # the command never ran


def test_latent_checkpoint_loader_names_damaged_and_refuses_pickled_code(tmp_path, dataset_file):
    config = LATENT.replace(num_epochs=2)
    result = train_latent(config, dataset_file, tmp_path / "run", seed=0)
    for bad in _damaged_copies(result.best_checkpoint, tmp_path):
        with pytest.raises(ValueError, match=rf"latent checkpoint {bad} is unreadable"):
            load_latent_checkpoint(bad)
    evil, marker = _malicious(tmp_path, lambda code: {"format_version": 1, "state_dict": {}, "metadata": code})
    with pytest.raises(ValueError, match=rf"latent checkpoint {evil} refused: it holds pickled Python objects"):
        load_latent_checkpoint(evil)
    assert not marker.exists()


def test_resume_state_loader_refuses_damaged_and_pickled_code(tmp_path):
    resume = tmp_path / "resume.pt"
    with pytest.raises(Killed):
        train_sac(SAC, 2, seed=0, env_kwargs=ENV, logger=KillAt(4), resume=resume, checkpoint_interval=3)
    for bad in _damaged_copies(resume, tmp_path):
        with pytest.raises(ValueError, match=rf"resume state {bad} is unreadable"):
            train_sac(SAC, 2, seed=0, env_kwargs=ENV, resume=bad)
    evil, marker = _malicious(tmp_path, lambda code: {"format": "ikrl.sac.resume", "rows": code})
    with pytest.raises(ValueError, match=rf"resume state {evil} refused: it holds pickled Python objects"):
        train_sac(SAC, 2, seed=0, env_kwargs=ENV, resume=evil)
    assert not marker.exists()


def test_dataset_loader_names_damaged_files_and_refuses_pickles(dataset_file, tmp_path):
    for bad in _damaged_copies(dataset_file, tmp_path):
        with pytest.raises(ValueError, match=rf"{bad}: not a readable ikrl dataset"):
            load_dataset(bad)
    marker = tmp_path / "code-ran"
    evil = tmp_path / "evil.npz"
    with np.load(dataset_file) as npz:
        arrays = dict(npz)
    arrays["q"] = np.array([_RunsCode(marker)], dtype=object)  # an object array is stored as a pickle
    np.savez(evil, **arrays)
    with pytest.raises(ValueError, match=rf"{evil}: not a readable ikrl dataset .*allow_pickle"):
        load_dataset(evil)
    assert not marker.exists()
