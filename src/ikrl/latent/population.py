"""Population training of latent models: every seed of a (kind, loss, N, latent dim) group in one process.

``train_latent_population(config, dataset, out_dirs, seeds=...)`` trains one model per seed, each
as ``ikrl.latent.train.train_latent`` trains it alone -- the same initial weights (drawn under
``torch.manual_seed(seed)``), the same generator (``torch.Generator().manual_seed(seed)``) for the
reparameterisation noise and the shuffling, in the same order -- but as one computation: the S
models' weights are stacked (``torch.func.stack_module_state``) and the objective of all of them is
one ``torch.func.vmap`` over ``functional_call``, so every layer of every seed is one batched
matmul (so a seed equals its ``train_latent`` run to float32 rounding, not bit for bit: which kernel
and summation order a batched matmul gets depends on the CPU; docs/reproducibility.md). The population minimises the sum of the seeds' objectives, so each seed's gradient is its
own; Adam is elementwise, so one Adam over the stacked weights is S independent Adams.

Per seed the outputs are today's: ``best.pt`` and ``last.pt`` in its ``out_dirs[i]`` and its
validation history; each result is a :class:`ikrl.latent.train.LatentTrainingResult`.

``batching="sequential"`` trains the seeds one after another with ``train_latent`` itself (one
process, one start-up, each seed's resume state in its own directory). Stacking pays where a
seed's matmuls are small (the default config's models: a job is mostly start-up and Python); at the
thesis's batch of 2,096 rows each matmul is large already and the stacked path is slower per seed,
most of all in bfloat16, where batched matmuls lose much of AMX's speed (docs/benchmarks.md).
"""

from __future__ import annotations

import copy
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import torch
from torch import nn
from torch.func import functional_call, stack_module_state, vmap

from ikrl import resume as common
from ikrl.latent import resume as latent_resume
from ikrl.latent.checkpoint import checkpoint_metadata, save_checkpoint
from ikrl.latent.config import LatentConfig
from ikrl.latent.kinds import latent_kind
from ikrl.latent.models import LatentModel
from ikrl.latent.objective import SplitTensors, autocast, check_finite, evaluate_model, objective_terms
from ikrl.latent.train import (
    LatentTrainingResult,
    MetricsLogger,
    history_columns,
    show_progress,
    train_latent,
    training_data,
)
from ikrl.validation import check_seeds

BATCHINGS = ("stacked", "sequential")


class _Member(nn.Module):
    """One model as a function of its inputs and the reparameterisation noise (no generator inside,
    so ``vmap`` can run it): (action, mu, log_sigma), its kind's objective outputs; mu and log_sigma
    None for a model without a latent; ``eps`` None: ``z = mu``."""

    def __init__(self, model: LatentModel) -> None:
        super().__init__()
        self.model = model
        self.outputs = latent_kind(model.kind).objective_outputs

    def forward(self, target, ee, q, eps=None):
        return tuple(self.outputs(self.model, target, ee, q, None if eps is None else lambda mu: eps))


def train_latent_population(
    config: LatentConfig,
    dataset_path: str | os.PathLike,
    out_dirs: Sequence[str | os.PathLike],
    *,
    seeds: Sequence[int],
    loggers: Sequence[MetricsLogger | None] | None = None,
    progress: bool | None = None,
    resume: str | os.PathLike | None = None,
    checkpoint_interval: int = 0,
    on_resume: Callable[[common.ResumeInfo], None] | Sequence[Callable[[common.ResumeInfo], None]] | None = None,
    batching: str = "stacked",
) -> list[LatentTrainingResult]:
    """Train one latent model per seed in this process; write ``best.pt``, ``last.pt`` per seed.

    ``loggers[i]`` gets seed i's validation rows as ``train_latent``'s logger does. ``batching``
    "stacked": one batched computation; ``resume`` is a resume state of the whole population
    (rewritten every ``checkpoint_interval`` epochs; a resumed run ends bit-identical to an
    uninterrupted one). "sequential": ``train_latent`` per seed, seed i's resume state in
    ``out_dirs[i]`` under ``resume``'s file name (:func:`resume_files`). The caller deletes the
    resume files after the outputs exist. ``on_resume``: one callback, or one per seed; seed i's is
    called with what seed i resumed from (sequential: its own state, so the seeds' resumes differ;
    stacked: the population's one state, given to every seed's callback).
    """
    seeds = check_seeds(seeds)
    out_dirs = [Path(d) for d in out_dirs]
    for name, values in (("out_dirs", out_dirs), ("loggers", loggers)):
        if values is not None and len(values) != len(seeds):
            raise ValueError(f"{name} has {len(values)} entries for {len(seeds)} seeds")
    if len(set(out_dirs)) != len(out_dirs):
        raise ValueError(f"the seeds' output directories must differ, got {[str(d) for d in out_dirs]}")
    if batching not in BATCHINGS:
        raise ValueError(f"latent batching must be one of {list(BATCHINGS)}, got {batching!r}")
    callbacks = _per_seed(on_resume, len(seeds))
    resumes = resume_files(resume, out_dirs, batching)
    if resumes[0] is not None:
        latent_resume.check_batching(resumes[0], batching)
    if batching == "sequential":
        return [
            train_latent(
                config,
                dataset_path,
                out_dir,
                seed=seed,
                logger=None if loggers is None else loggers[i],
                progress=progress,
                resume=resumes[i],
                checkpoint_interval=checkpoint_interval,
                on_resume=callbacks[i],
            )
            for i, (seed, out_dir) in enumerate(zip(seeds, out_dirs))
        ]
    distinct = list(dict.fromkeys(c for c in callbacks if c is not None))

    def every_seeds(info: common.ResumeInfo) -> None:  # one state resumes every seed
        for callback in distinct:
            callback(info)

    return _train_stacked(config, dataset_path, out_dirs, seeds, loggers, progress, resume, checkpoint_interval,
                          every_seeds if distinct else None)  # fmt: skip


def _per_seed(on_resume, n: int) -> list:
    """``on_resume`` as one callback (or None) per seed."""
    if on_resume is None or callable(on_resume):
        return [on_resume] * n
    if len(on_resume) != n:
        raise ValueError(f"on_resume has {len(on_resume)} callbacks for {n} seeds")
    return list(on_resume)


def resume_files(
    resume: str | os.PathLike | None, out_dirs: Sequence[str | os.PathLike], batching: str
) -> list[Path | None]:
    """The resume-state files a population job writes: ``resume`` itself when stacked (one state of
    the whole population), one per seed directory under ``resume``'s name when sequential."""
    if batching == "stacked":
        return [None if resume is None else Path(resume)]
    return [None if resume is None else Path(d) / Path(resume).name for d in out_dirs]


def _train_stacked(config, dataset_path, out_dirs, seeds, loggers, progress, resume, checkpoint_interval,
                   on_resume) -> list[LatentTrainingResult]:  # fmt: skip
    import pandas as pd
    from tqdm import tqdm

    dataset, lengths, (train, val, test) = training_data(config, dataset_path)
    n, draws_noise = len(seeds), latent_kind(config.kind).has_latent_dim  # a latent is sampled in training

    previous_threads = torch.get_num_threads()
    if config.num_threads is not None:
        torch.set_num_threads(config.num_threads)
    started = time.perf_counter()
    try:
        models = []
        for seed in seeds:  # each seed's initial weights, drawn as train_latent draws them
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(seed)
                models.append(config.build_model())
        generators = [torch.Generator().manual_seed(seed) for seed in seeds]
        members = [_Member(model).train() for model in models]
        params, buffers = stack_module_state(members)
        base = copy.deepcopy(members[0]).to("meta")
        optimizer = torch.optim.Adam(list(params.values()), lr=config.learning_rate)

        def member_objective(p, b, target, ee, q, label, eps):
            action, mu, log_sigma = functional_call(base, (p, b), (target, ee, q, eps))
            loss, terms = objective_terms(action, mu, log_sigma, SplitTensors(target, ee, q, label), config, lengths)
            return loss, terms

        def batched(split_dims: int | None, with_noise: bool):
            label_dim = None if train.label is None else split_dims
            return vmap(member_objective, in_dims=(0, 0, split_dims, split_dims, split_dims, label_dim,
                                                   0 if with_noise else None))  # fmt: skip

        shared_batch, own_batch, plain = batched(None, draws_noise), batched(0, draws_noise), batched(None, False)

        n_train = len(train)
        starts = range(0, n_train, config.batch_size)
        histories: list[list[dict[str, float]]] = [[] for _ in seeds]
        best_val = [math.inf] * n
        best_epoch = [-1] * n
        best_state: list[dict[str, torch.Tensor] | None] = [None] * n
        last_epoch = config.num_epochs - 1
        start_epoch = 0
        identity = latent_resume.population_identity(config.to_dict(), seeds, dataset.metadata)
        if resume is not None and Path(resume).exists():
            start_epoch, histories, best_val, best_epoch, best_state, info = latent_resume.load_population(
                resume, identity, params, optimizer, generators
            )
            if on_resume is not None:
                on_resume(info)
            for logger, history in zip(loggers or [], histories):
                for row in history if logger is not None else ():
                    logger.log_metrics({k: v for k, v in row.items() if k != "epoch"}, step=row["epoch"])

        def evaluate(split: SplitTensors) -> list[dict[str, float]]:
            with torch.no_grad(), autocast(config):
                _, terms = plain(params, buffers, split.target, split.ee, split.q, split.label, None)
            return [{k: float(v[s]) for k, v in terms.items()} for s in range(n)]

        bar = tqdm(total=config.num_epochs, initial=start_epoch, disable=not show_progress(progress),
                   file=sys.stderr, desc=f"{config.kind} N={config.n_joints} seeds={seeds}", mininterval=1.0)  # fmt: skip
        try:
            for epoch in range(start_epoch, config.num_epochs):
                orders = [torch.randperm(n_train, generator=g) for g in generators] if config.shuffle else None
                sums: dict[str, torch.Tensor] = {}
                for start in starts:
                    index = slice(start, start + config.batch_size)
                    if orders is None:
                        batch, run = train.rows(index), shared_batch
                    else:
                        rows = [train.rows(order[index]) for order in orders]
                        label = None if train.label is None else torch.stack([r.label for r in rows])
                        batch = SplitTensors(
                            torch.stack([r.target for r in rows]),
                            torch.stack([r.ee for r in rows]),
                            torch.stack([r.q for r in rows]),
                            label,
                        )
                        run = own_batch
                    size = batch.q.shape[-2]
                    eps = None
                    if draws_noise:
                        eps = torch.stack([torch.randn((size, config.latent_dim), generator=g) for g in generators])
                    with autocast(config):
                        losses, terms = run(params, buffers, batch.target, batch.ee, batch.q, batch.label, eps)
                    for s in range(n):
                        check_finite({k: v[s] for k, v in terms.items()}, epoch, "train")
                    optimizer.zero_grad(set_to_none=True)
                    losses.sum().backward()
                    optimizer.step()
                    weight = size / n_train
                    for k, v in terms.items():
                        sums[k] = sums.get(k, 0.0) + v.detach() * weight
                bar.update(1)
                checkpointing = resume is not None and checkpoint_interval > 0
                if checkpointing:
                    common.write_progress(resume, epoch + 1)
                if epoch % config.val_interval == 0 or epoch == last_epoch:
                    for s, val_terms in enumerate(evaluate(val)):
                        check_finite(val_terms, epoch, "val")
                        row = {"epoch": epoch, **{f"train_{k}": float(v[s]) for k, v in sums.items()},
                               **{f"val_{k}": v for k, v in val_terms.items()}}  # fmt: skip
                        histories[s].append(row)
                        if loggers is not None and loggers[s] is not None:
                            loggers[s].log_metrics({k: v for k, v in row.items() if k != "epoch"}, step=epoch)
                        if val_terms["loss"] < best_val[s]:
                            best_val[s], best_epoch[s] = val_terms["loss"], epoch
                            best_state[s] = _member_state(params, buffers, s)
                    bar.set_postfix(best=f"{min(best_val):.4f}", refresh=False)
                if checkpointing and (epoch + 1) % checkpoint_interval == 0 and epoch != last_epoch:
                    latent_resume.save_population(resume, identity, params, optimizer, generators, epoch + 1,
                                                  histories, best_val, best_epoch, best_state)  # fmt: skip
        finally:
            bar.close()

        results = []
        for s, seed in enumerate(seeds):
            model = models[s]
            base_metadata = checkpoint_metadata(config, seed, model, dataset.metadata, dataset_path)

            def finish(role: str, epoch: int, val_row: Mapping[str, float], *, model=model, s=s,
                       base_metadata=base_metadata) -> dict[str, Any]:  # fmt: skip
                test_terms = evaluate_model(model, test, config, lengths) if test is not None else {}
                metadata = {**base_metadata, "role": role, "epoch": epoch, "val_loss": val_row["val_loss"],
                            "val_distance": val_row["val_distance"], "test_loss": test_terms.get("loss"),
                            "test_distance": test_terms.get("distance")}  # fmt: skip
                save_checkpoint(out_dirs[s] / f"{role}.pt", model, metadata)
                return metadata

            history = histories[s]
            model.load_state_dict(_member_state(params, buffers, s))
            finish("last", int(history[-1]["epoch"]), history[-1])  # an int in the row
            model.load_state_dict(best_state[s])
            best_metadata = finish("best", best_epoch[s], next(r for r in history if r["epoch"] == best_epoch[s]))
            results.append(
                LatentTrainingResult(
                    best_checkpoint=out_dirs[s] / "best.pt",
                    last_checkpoint=out_dirs[s] / "last.pt",
                    best_epoch=best_epoch[s],
                    best_val_loss=best_val[s],
                    test_loss=best_metadata["test_loss"],
                    test_distance=best_metadata["test_distance"],
                    history=pd.DataFrame(history).reindex(columns=history_columns()),
                    metadata=best_metadata,
                    elapsed_seconds=time.perf_counter() - started,
                )
            )
    finally:
        torch.set_num_threads(previous_threads)
    return results


def _member_state(params: dict[str, torch.Tensor], buffers: dict[str, torch.Tensor], s: int) -> dict[str, torch.Tensor]:
    """Seed s's weights as its model's state dict (the member wrapper's "model." prefix dropped)."""
    state = {**{k: v[s] for k, v in params.items()}, **{k: v[s] for k, v in buffers.items()}}
    return {k.removeprefix("model."): v.detach().clone() for k, v in state.items()}
