"""Training one latent model (thesis Sec. 4.5, Table 9.2): the loop, its history and its outputs.

:func:`train_latent` trains one model (one (kind, N, latent dim, loss, seed) of the grid,
docs/thesis.md §6) on a dataset file written by :func:`ikrl.data.save_dataset`:

* Adam on the objective (``ikrl.latent.objective``), mini-batches of ``batch_size`` in dataset
  order (``shuffle`` False, the thesis's) or reshuffled every epoch from the run's generator. The
  imitation term needs a dataset with action labels (target mode "action").
* Validation after epoch 0 and every ``val_interval`` epochs (and after the last): the
  model in eval mode (``z = mu``) on the whole validation split; ``val_loss`` is the
  objective there (KL included for the VAE). The best-by-``val_loss`` weights and the last
  ones are written to ``best.pt`` and ``last.pt`` (``ikrl.latent.checkpoint``, atomically, at the
  end); both are then evaluated on the test split, whose ``test_loss`` / ``test_distance`` go
  into their metadata.
* A ``logger`` (an ``ikrl.tracking.MetricsLogger``: anything with ``log_metrics(dict, step=...)``, e.g. a
  ``JobRun``) gets one call per validation with ``train_*`` (the epoch's means over its
  batches, train mode) and ``val_*`` of ``loss``, ``reconstruction``, ``distance``,
  ``imitation`` (with labels), ``kl`` and ``log_sigma`` (mean log sigma; VAE).
* A NaN or infinite loss term raises :class:`ikrl.latent.objective.NonFiniteLossError` naming the
  epoch and term.
* ``torch.set_num_threads(num_threads)`` for the run (default 1; restored afterwards).
  Everything random (initial weights, the reparameterisation noise, shuffling) comes from
  ``seed``: the same config, dataset and seed give the same weights and history.
* With a resume file (``ikrl.latent.resume``) a killed run continues where its last state was
  saved and ends bit-identical to an uninterrupted one.

``ikrl.latent.population`` trains every seed of a group as one computation with the same pieces
(:func:`training_data`, :func:`history_columns`, :class:`LatentTrainingResult`).
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from ikrl.data import load_dataset
from ikrl.latent import resume as latent_resume
from ikrl.latent.checkpoint import checkpoint_metadata, save_checkpoint
from ikrl.latent.config import LatentConfig
from ikrl.latent.objective import TERMS, check_finite, evaluate_model, objective, split_tensors
from ikrl.resume import ResumeInfo, write_progress
from ikrl.tracking import MetricsLogger
from ikrl.validation import require_int


@dataclass(frozen=True)
class LatentTrainingResult:
    """What :func:`train_latent` produced. ``history``: one row per validation."""

    best_checkpoint: Path
    last_checkpoint: Path
    best_epoch: int
    best_val_loss: float
    test_loss: float | None
    test_distance: float | None
    history: Any  # pandas.DataFrame
    metadata: dict[str, Any]  # the best checkpoint's
    elapsed_seconds: float


def history_columns() -> list[str]:
    """Columns of the validation history: ``epoch``, then ``train_<term>`` and ``val_<term>``."""
    return ["epoch"] + [f"{split}_{k}" for split in ("train", "val") for k in TERMS]


def show_progress(progress: bool | None) -> bool:
    """Whether to show a progress bar: ``progress`` if given, else only when stderr is a terminal."""
    if progress is not None:
        return bool(progress)
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


def training_data(config: LatentConfig, dataset_path: str | os.PathLike):
    """The dataset (checked against ``config``), its segment lengths and its train / val / test splits
    as tensors (test None when empty); ValueError naming the file without a validation split."""
    dataset = load_dataset(
        dataset_path,
        expect={"n_joints": config.n_joints, "mode": config.dataset_mode, "target_mode": config.target_mode},
    )
    for split, why in (("val", "validation"), ("test", "test (Table 5.1 reports each model's test loss)")):
        if dataset.metadata["sizes"][split] < 1:
            raise ValueError(f"{dataset_path}: the dataset has no {why} split")
    lengths = torch.tensor(dataset.metadata["segment_lengths"], dtype=torch.float32)
    train, val = split_tensors(dataset.split("train")), split_tensors(dataset.split("val"))
    test = split_tensors(dataset.split("test")) if dataset.metadata["sizes"]["test"] > 0 else None
    return dataset, lengths, (train, val, test)


def train_latent(
    config: LatentConfig,
    dataset_path: str | os.PathLike,
    out_dir: str | os.PathLike,
    *,
    seed: int,
    logger: MetricsLogger | None = None,
    progress: bool | None = None,
    resume: str | os.PathLike | None = None,
    checkpoint_interval: int = 0,
    on_resume: Callable[[ResumeInfo], None] | None = None,
) -> LatentTrainingResult:
    """Train one latent model; write ``best.pt`` and ``last.pt`` in ``out_dir``.

    The dataset must have ``n_joints``, ``mode`` and ``target_mode`` of ``config``
    (else ValueError from :func:`ikrl.data.load_dataset`) and a non-empty validation split.
    ``progress`` None shows a tqdm bar only when stderr is a terminal.

    ``resume``: a resume-state file (``ikrl.latent.resume``). If it exists, training continues
    from it (``on_resume`` gets the :class:`ikrl.resume.ResumeInfo`; the restored history is
    replayed into ``logger``); another run's state is refused. With ``checkpoint_interval`` > 0
    it is rewritten after every that many epochs. The caller deletes it once its outputs exist.
    """
    import pandas as pd
    from tqdm import tqdm

    seed = require_int("seed", seed, 0)
    dataset, lengths, (train, val, test) = training_data(config, dataset_path)
    out_dir = Path(out_dir)

    previous_threads = torch.get_num_threads()
    if config.num_threads is not None:
        torch.set_num_threads(config.num_threads)
    started = time.perf_counter()
    try:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            model = config.build_model()
        generator = torch.Generator().manual_seed(seed)
        optimizer = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
        model.train()

        n_train = len(train)
        starts = range(0, n_train, config.batch_size)
        history: list[dict[str, float]] = []
        best_state: dict[str, torch.Tensor] | None
        best_val, best_epoch, best_state = math.inf, -1, None
        last_epoch = config.num_epochs - 1
        start_epoch = 0
        run_identity = latent_resume.identity(config.to_dict(), seed, dataset.metadata)
        if resume is not None and Path(resume).exists():
            info, loop = latent_resume.load(resume, run_identity, model=model, optimizer=optimizer, generator=generator)
            start_epoch, history = loop["epochs_done"], loop["history"]
            best_val, best_epoch, best_state = loop["best_val"], loop["best_epoch"], loop["best_state"]
            if on_resume is not None:
                on_resume(info)
            if logger is not None:  # the new run's metrics cover the whole history
                for row in history:
                    logger.log_metrics({k: v for k, v in row.items() if k != "epoch"}, step=row["epoch"])
        saving_to = resume if checkpoint_interval > 0 else None  # where the state is rewritten as the run goes
        bar = tqdm(total=config.num_epochs, initial=start_epoch, disable=not show_progress(progress),
                   file=sys.stderr, desc=f"{config.kind} N={config.n_joints}", mininterval=1.0)  # fmt: skip
        try:
            for epoch in range(start_epoch, config.num_epochs):
                order = torch.randperm(n_train, generator=generator) if config.shuffle else None
                sums: dict[str, torch.Tensor] = {}
                for start in starts:
                    index = slice(start, start + config.batch_size)
                    batch = train.rows(index if order is None else order[index])
                    loss, terms = objective(model, batch, config, lengths, generator)
                    check_finite(terms, epoch, "train")
                    optimizer.zero_grad(set_to_none=True)
                    loss.backward()
                    optimizer.step()
                    weight = len(batch) / n_train
                    for k, v in terms.items():
                        sums[k] = sums.get(k, 0.0) + v.detach() * weight
                bar.update(1)
                if saving_to is not None:
                    write_progress(saving_to, epoch + 1)
                if epoch % config.val_interval == 0 or epoch == last_epoch:
                    val_terms = evaluate_model(model, val, config, lengths)
                    check_finite(val_terms, epoch, "val")
                    row = {"epoch": epoch, **{f"train_{k}": float(v) for k, v in sums.items()},
                           **{f"val_{k}": v for k, v in val_terms.items()}}  # fmt: skip
                    history.append(row)
                    if logger is not None:
                        logger.log_metrics({k: v for k, v in row.items() if k != "epoch"}, step=epoch)
                    if val_terms["loss"] < best_val:
                        best_val, best_epoch = val_terms["loss"], epoch
                        best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
                    bar.set_postfix(val_loss=f"{val_terms['loss']:.4f}", best=f"{best_val:.4f}", refresh=False)
                if saving_to is not None and (epoch + 1) % checkpoint_interval == 0 and epoch != last_epoch:
                    latent_resume.save(saving_to, run_identity, model=model, optimizer=optimizer, generator=generator,
                                       epochs_done=epoch + 1, history=history, best_val=best_val,
                                       best_epoch=best_epoch, best_state=best_state)  # fmt: skip
        finally:
            bar.close()

        last_val = history[-1]
        base = checkpoint_metadata(config, seed, model, dataset.metadata, dataset_path)

        def finish(role: str, epoch: int, val_terms: Mapping[str, float]) -> dict[str, Any]:
            test_terms = evaluate_model(model, test, config, lengths) if test is not None else {}
            metadata = {**base, "role": role, "epoch": epoch, "val_loss": val_terms["val_loss"],
                        "val_distance": val_terms["val_distance"], "test_loss": test_terms.get("loss"),
                        "test_distance": test_terms.get("distance")}  # fmt: skip
            save_checkpoint(out_dir / f"{role}.pt", model, metadata)
            return metadata

        finish("last", int(last_val["epoch"]), last_val)  # an int in the row
        assert best_state is not None  # the last epoch is always validated, and its loss is finite
        model.load_state_dict(best_state)
        best_metadata = finish("best", best_epoch, next(row for row in history if row["epoch"] == best_epoch))
    finally:
        torch.set_num_threads(previous_threads)
    frame = pd.DataFrame(history).reindex(columns=history_columns())
    return LatentTrainingResult(
        best_checkpoint=out_dir / "best.pt",
        last_checkpoint=out_dir / "last.pt",
        best_epoch=best_epoch,
        best_val_loss=best_val,
        test_loss=best_metadata["test_loss"],
        test_distance=best_metadata["test_distance"],
        history=frame,
        metadata=best_metadata,
        elapsed_seconds=time.perf_counter() - started,
    )
