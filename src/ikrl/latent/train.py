"""Training the latent models, their checkpoints, and loading them back (thesis Sec. 4.5, Table 9.2).

:func:`train_latent` trains one model (one (kind, N, latent dim, loss, seed) of the grid,
FACTS §6) on a dataset file written by :func:`ikrl.data.save_dataset`:

* Adam on the objective, mini-batches of ``batch_size`` in dataset order (``shuffle``
  False, the thesis's) or reshuffled every epoch from the run's generator.
  VAE objective: ``w_rec * L_IK + w_kl * KL`` with ``z`` sampled (reparameterised);
  supervised objective: ``w_rec * L_IK``. ``L_IK = w_dist * L_dist (+ w_imi * L_imi)``,
  the imitation term only for ``loss="imitation"`` (it needs a dataset with action
  labels, target mode "action"); with labels present its value is reported either way.
* Validation after epoch 0 and every ``val_interval`` epochs (and after the last): the
  model in eval mode (``z = mu``) on the whole validation split; ``val_loss`` is the
  objective there (KL included for the VAE). The best-by-``val_loss`` weights and the last
  ones are written to ``best.pt`` and ``last.pt`` (atomically, at the end); both are then
  evaluated on the test split, whose ``test_loss`` / ``test_distance`` go into their metadata.
* A ``logger`` (anything with ``log_metrics(dict, step=...)``, e.g. an ``ikrl.tracking``
  ``JobRun``) gets one call per validation with ``train_*`` (the epoch's means over its
  batches, train mode) and ``val_*`` of ``loss``, ``reconstruction``, ``distance``,
  ``imitation`` (with labels), ``kl`` and ``log_sigma`` (mean log sigma; VAE).
* A NaN or infinite loss term raises :class:`NonFiniteLossError` naming the epoch and term.
* ``torch.set_num_threads(num_threads)`` for the run (default 1; restored afterwards).
  Everything random (initial weights, the reparameterisation noise, shuffling) comes from
  ``seed``: the same config, dataset and seed give the same weights and history.

Checkpoints are ``{"format_version": 1, "state_dict": {name: tensor}, "metadata": {...}}``
with plain Python values only, so ``torch.load(path, weights_only=True)`` reads them.
Metadata: ``kind`` ("vae" | "supervised"), ``n_joints``, ``latent_dim`` (None for
supervised), ``loss`` ("distance" | "imitation"), ``seed``, ``role`` ("best" | "last"),
``epoch``, ``val_loss``, ``val_distance``, ``test_loss``, ``test_distance``, ``model``
(constructor arguments), ``config`` (:meth:`LatentConfig.to_dict`), ``dataset`` (the
dataset's metadata), ``dataset_path``, ``ikrl_version``, ``torch_version``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch

from ikrl.data import IKDataset, load_dataset
from ikrl.io import atomic_output, load_weights_only
from ikrl.latent import resume as latent_resume
from ikrl.latent.losses import ik_loss, kl_divergence
from ikrl.latent.models import ACTIVATIONS, CVAE, FEATURES, Regressor, build_model
from ikrl.resume import ResumeInfo, write_progress

CHECKPOINT_FORMAT_VERSION = 1
KINDS = ("vae", "supervised")
LOSSES = ("distance", "imitation")
PRECISIONS = ("float32", "bfloat16")
TERMS = ("loss", "reconstruction", "distance", "imitation", "kl", "log_sigma")
"""Reported quantities, in the order of the history's columns."""

THESIS_IMITATION_WEIGHT = 0.01
THESIS_SUPERVISED = {"learning_rate": 0.0015, "num_epochs": 3001}


class NonFiniteLossError(ValueError):
    """A loss term became NaN or infinite; the run cannot go on."""

    def __init__(self, epoch: int, term: str, value: float, split: str = "train") -> None:
        self.epoch, self.term, self.value, self.split = epoch, term, value, split
        super().__init__(f"non-finite {split} loss term {term!r} = {value} at epoch {epoch}")


class MetricsLogger(Protocol):
    def log_metrics(self, metrics: Mapping[str, float], step: int | None = None) -> None: ...


# --------------------------------------------------------------------------- config


@dataclass(frozen=True)
class LatentConfig:
    """Hyperparameters of one latent-model run; defaults are Table 9.2 (the VAE).

    Model
        kind: "vae" (the conditional VAE) or "supervised" (the regressor).
        n_joints: N. latent_dim: VAE latent size (thesis 2, 4, 8); None (or 0) for supervised.
        encoder_hidden, decoder_hidden: VAE hidden sizes ([128, 128], [256, 256]).
        regressor_hidden: the supervised model's hidden sizes ([256, 256], thesis code).
        activation: hidden activation ("relu").
        postprocess, action_min, action_max: the PostProcessor (tanh to [-1, 1]) in training.
        features: what the networks see: "raw" (Table 4.1: target, ee, q as they are) or
            "relative" (target - ee, cos q, sin q; not in the thesis), see ``ikrl.latent.models``.
    Loss
        loss: "distance" (distance loss only) or "imitation" (distance + imitation; needs
            target_mode "action"). imitation_loss_weight is used only for "imitation"
            (Table 9.2 lists 0.001 for the distance runs, whose POSITION datasets carry no
            label; the imitation runs used 0.01, see :meth:`thesis`).
        kl_loss_weight, reconstruction_loss_weight, distance_loss_weight: Table 9.2.
    Optimisation
        num_epochs, learning_rate, batch_size, shuffle, val_interval: Table 9.2 (the
            supervised model: lr 0.0015, 3001 epochs, see :meth:`thesis`).
    Data
        dataset_mode, target_mode: what the dataset file must be (checked on loading).
    Runtime
        num_threads: ``torch.set_num_threads`` for the run; None leaves torch's setting.
        precision: "float32", or "bfloat16": the networks' matmuls under ``torch.autocast`` in
            bfloat16 (weights, losses and Adam stay float32); fast where the CPU has bfloat16
            units (AMX, AVX-512 BF16), slow elsewhere.
    """

    n_joints: int
    kind: str = "vae"
    latent_dim: int | None = None
    loss: str = "distance"
    # optimisation (Table 9.2)
    num_epochs: int = 5001
    learning_rate: float = 0.003
    val_interval: int = 5
    batch_size: int = 2096
    shuffle: bool = False
    # networks
    encoder_hidden: tuple[int, ...] = (128, 128)
    decoder_hidden: tuple[int, ...] = (256, 256)
    regressor_hidden: tuple[int, ...] = (256, 256)
    activation: str = "relu"
    postprocess: bool = True
    action_min: float = -1.0
    action_max: float = 1.0
    features: str = "raw"
    # loss weights (Table 9.2)
    kl_loss_weight: float = 0.001
    reconstruction_loss_weight: float = 1.0
    distance_loss_weight: float = 1.0
    imitation_loss_weight: float = 0.001
    # data
    dataset_mode: str = "target_gaussian"
    target_mode: str = "position"
    # runtime
    num_threads: int | None = 1
    precision: str = "float32"

    _TUPLE_FIELDS = ("encoder_hidden", "decoder_hidden", "regressor_hidden")

    def __post_init__(self) -> None:
        from ikrl.data import MODES, TARGET_MODES

        for f in dataclasses.fields(self):  # numpy scalars become plain Python
            value = getattr(self, f.name)
            if isinstance(value, np.integer) and not isinstance(value, np.bool_):
                object.__setattr__(self, f.name, int(value))
            elif isinstance(value, np.floating):
                object.__setattr__(self, f.name, float(value))
        for name in self._TUPLE_FIELDS:
            value = getattr(self, name)
            if isinstance(value, (list, tuple)):
                object.__setattr__(self, name, tuple(int(v) if isinstance(v, np.integer) else v for v in value))
            value = getattr(self, name)
            if not isinstance(value, tuple) or not value or not all(_is_int(v) and v >= 1 for v in value):
                raise ValueError(f"LatentConfig.{name} must be a non-empty sequence of positive ints, got {value!r}")
        choices = {"kind": KINDS, "loss": LOSSES, "activation": tuple(ACTIVATIONS), "dataset_mode": MODES,
                   "target_mode": TARGET_MODES, "features": FEATURES, "precision": PRECISIONS}  # fmt: skip
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"LatentConfig.{name} must be one of {allowed}, got {getattr(self, name)!r}")
        minimum = {"n_joints": 1, "num_epochs": 1, "val_interval": 1, "batch_size": 1}
        for name, low in minimum.items():
            if not _is_int(getattr(self, name)) or getattr(self, name) < low:
                raise ValueError(f"LatentConfig.{name} must be an int >= {low}, got {getattr(self, name)!r}")
        if self.kind == "vae":
            if not _is_int(self.latent_dim) or self.latent_dim < 1:
                raise ValueError(f"LatentConfig.latent_dim must be an int >= 1 for kind 'vae', got {self.latent_dim!r}")
        elif self.latent_dim not in (None, 0):
            raise ValueError(f"LatentConfig.latent_dim must be None for kind 'supervised', got {self.latent_dim!r}")
        else:
            object.__setattr__(self, "latent_dim", None)
        reals = ("learning_rate", "action_min", "action_max", "kl_loss_weight", "reconstruction_loss_weight",
                 "distance_loss_weight", "imitation_loss_weight")  # fmt: skip
        for name in reals:
            value = getattr(self, name)
            if not _is_real(value) or not math.isfinite(value):
                raise ValueError(f"LatentConfig.{name} must be a finite number, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.learning_rate <= 0:
            raise ValueError(f"LatentConfig.learning_rate must be > 0, got {self.learning_rate}")
        for name in reals[3:]:
            if getattr(self, name) < 0:
                raise ValueError(f"LatentConfig.{name} must be >= 0, got {getattr(self, name)}")
        if not self.action_min < self.action_max:
            raise ValueError(f"LatentConfig.action_min must be < action_max, got {self.action_min}, {self.action_max}")
        for name in ("shuffle", "postprocess"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"LatentConfig.{name} must be a bool, got {getattr(self, name)!r}")
        if self.num_threads is not None and (not _is_int(self.num_threads) or self.num_threads < 1):
            raise ValueError(f"LatentConfig.num_threads must be None or an int >= 1, got {self.num_threads!r}")
        if self.loss == "imitation" and self.target_mode != "action":
            raise ValueError(
                "LatentConfig.loss 'imitation' needs action labels: target_mode must be 'action', "
                f"got {self.target_mode!r}"
            )

    @classmethod
    def thesis(
        cls, kind: str, n_joints: int, latent_dim: int | None = None, loss: str = "distance", **overrides: Any
    ) -> LatentConfig:
        """The thesis's settings for one experiment of FACTS §6.

        VAE: Table 9.2. Supervised: lr 0.0015, 3001 epochs. ``loss="imitation"``: target
        mode "action" and imitation weight 0.01. ``overrides`` go last.
        """
        settings: dict[str, Any] = {"kind": kind, "n_joints": n_joints, "latent_dim": latent_dim, "loss": loss}
        if kind == "supervised":
            settings.update(THESIS_SUPERVISED)
        if loss == "imitation":
            settings.update(target_mode="action", imitation_loss_weight=THESIS_IMITATION_WEIGHT)
        return cls(**{**settings, **overrides})

    def replace(self, **changes: Any) -> LatentConfig:
        return dataclasses.replace(self, **changes)

    @property
    def effective_imitation_weight(self) -> float:
        """The imitation weight the objective uses: 0 unless ``loss == "imitation"``."""
        return self.imitation_loss_weight if self.loss == "imitation" else 0.0

    def to_dict(self) -> dict[str, Any]:
        """Plain Python values (tuples as lists), for YAML, MLflow params or a checkpoint."""
        return {
            f.name: list(getattr(self, f.name)) if f.name in self._TUPLE_FIELDS else getattr(self, f.name)
            for f in dataclasses.fields(self)
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LatentConfig:
        """Inverse of ``to_dict``; missing keys take their defaults, unknown keys are refused."""
        if not isinstance(data, Mapping):
            raise ValueError(f"LatentConfig.from_dict needs a mapping, got {type(data).__name__}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown LatentConfig keys {unknown}; known keys: {sorted(known)}")
        if "n_joints" not in data:
            raise ValueError("LatentConfig needs 'n_joints'")
        return cls(**dict(data))

    def build_model(self) -> CVAE | Regressor:
        """A freshly initialised model (uses torch's global generator)."""
        common = {"activation": self.activation, "postprocess": self.postprocess,
                  "action_min": self.action_min, "action_max": self.action_max, "features": self.features}  # fmt: skip
        if self.kind == "vae":
            return CVAE(self.n_joints, self.latent_dim, self.encoder_hidden, self.decoder_hidden, **common)
        return Regressor(self.n_joints, self.regressor_hidden, **common)


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _is_real(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


# --------------------------------------------------------------------------- objective


@dataclass(frozen=True)
class _Split:
    target: torch.Tensor
    ee: torch.Tensor
    q: torch.Tensor
    label: torch.Tensor | None

    def __len__(self) -> int:
        return len(self.q)

    def rows(self, index: slice | torch.Tensor) -> _Split:
        return _Split(self.target[index], self.ee[index], self.q[index],
                      None if self.label is None else self.label[index])  # fmt: skip


def _tensors(dataset: IKDataset) -> _Split:
    def t(x: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(np.ascontiguousarray(x), dtype=torch.float32)

    return _Split(t(dataset.target), t(dataset.ee), t(dataset.q), None if dataset.action is None else t(dataset.action))


def objective(
    model: CVAE | Regressor,
    batch: _Split,
    config: LatentConfig,
    lengths: torch.Tensor | float = 1.0,
    generator: torch.Generator | None = None,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """The training objective on ``batch`` and its terms (see the module docstring).

    The VAE samples ``z`` in training mode and uses ``mu`` in eval mode.
    """
    with autocast(config):
        if isinstance(model, CVAE):
            out = model(batch.target, batch.ee, batch.q, generator=generator)
            return objective_terms(out.action, out.mu, out.log_sigma, batch, config, lengths)
        return objective_terms(model(batch.target, batch.ee, batch.q), None, None, batch, config, lengths)


def objective_terms(
    action: torch.Tensor,
    mu: torch.Tensor | None,
    log_sigma: torch.Tensor | None,
    batch: _Split,
    config: LatentConfig,
    lengths: torch.Tensor | float = 1.0,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """The objective of a model's output on ``batch`` (``mu`` and ``log_sigma`` None: supervised).

    Computed in float32 (the model's matmuls may run in bfloat16, ``LatentConfig.precision``)."""
    action = action.float()
    reconstruction, terms = ik_loss(
        batch.target, action, batch.q, batch.label,
        distance_weight=config.distance_loss_weight, imitation_weight=config.effective_imitation_weight,
        lengths=lengths,
    )  # fmt: skip
    loss = config.reconstruction_loss_weight * reconstruction
    terms["reconstruction"] = reconstruction
    if mu is not None:
        mu, log_sigma = mu.float(), log_sigma.float()
        kl = kl_divergence(mu, log_sigma)
        loss = loss + config.kl_loss_weight * kl
        terms["kl"] = kl
        terms["log_sigma"] = log_sigma.mean()
    terms["loss"] = loss
    return loss, terms


def autocast(config: LatentConfig):
    """The matmuls in bfloat16 (float32 weights, losses and optimiser) when ``config.precision`` says so."""
    return torch.autocast("cpu", dtype=torch.bfloat16, enabled=config.precision == "bfloat16")


_GUARD_ORDER = ("distance", "imitation", "kl", "log_sigma", "reconstruction", "loss")
"""The non-finite guard names the first bad term in this order: the parts before their sums."""


def _check_finite(terms: Mapping[str, float | torch.Tensor], epoch: int, split: str) -> None:
    for k in _GUARD_ORDER:
        if k in terms:
            value = float(terms[k].detach()) if isinstance(terms[k], torch.Tensor) else float(terms[k])
            if not math.isfinite(value):
                raise NonFiniteLossError(epoch, k, value, split)


@torch.no_grad()
def evaluate_model(
    model: CVAE | Regressor, split: _Split, config: LatentConfig, lengths: torch.Tensor | float = 1.0
) -> dict[str, float]:
    """The objective's terms on a whole split, in eval mode (``z = mu``); the mode is restored."""
    was_training = model.training
    model.eval()
    try:
        _, terms = objective(model, split, config, lengths)
    finally:
        model.train(was_training)
    return {k: float(v) for k, v in terms.items()}


# --------------------------------------------------------------------------- checkpoints


def save_checkpoint(path: str | os.PathLike, model: CVAE | Regressor, metadata: Mapping[str, Any]) -> Path:
    """Write ``{"format_version", "state_dict", "metadata"}`` to ``path`` atomically."""
    state = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    payload = {"format_version": CHECKPOINT_FORMAT_VERSION, "state_dict": state, "metadata": dict(metadata)}
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as handle:
            torch.save(payload, handle)
    return Path(path)


REQUIRED_METADATA = ("kind", "n_joints", "latent_dim", "loss", "seed", "epoch", "val_loss", "model")


def load_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    """The checkpoint's payload (``weights_only=True``); ValueError naming the file if it is unusable."""
    path = Path(path)
    payload = load_weights_only(path, "latent checkpoint")  # names the file: corrupt, truncated, pickled code
    if not isinstance(payload, dict) or not isinstance(payload.get("metadata"), dict):
        raise ValueError(f"{path}: not an ikrl latent checkpoint (no metadata)")
    if payload.get("format_version") != CHECKPOINT_FORMAT_VERSION:
        raise ValueError(
            f"{path}: checkpoint format_version is {payload.get('format_version')!r}, "
            f"this ikrl reads {CHECKPOINT_FORMAT_VERSION}"
        )
    missing = [k for k in REQUIRED_METADATA if k not in payload["metadata"]]
    if missing:
        raise ValueError(f"{path}: checkpoint metadata lacks {missing}")
    return payload


def load_latent_model(
    path: str | os.PathLike,
    expect_kind: str | None = None,
    expect_n_joints: int | None = None,
    expect_latent_dim: int | None = None,
) -> tuple[CVAE | Regressor, dict[str, Any]]:
    """Rebuild the model of a checkpoint, in eval mode, and return it with its metadata.

    Each ``expect_*`` that is not None must equal the checkpoint's value, else ValueError
    naming the file, the key and both values.
    """
    payload = load_checkpoint(path)
    metadata = payload["metadata"]
    for key, wanted in (("kind", expect_kind), ("n_joints", expect_n_joints), ("latent_dim", expect_latent_dim)):
        if wanted is not None and metadata[key] != wanted:
            raise ValueError(f"{path}: checkpoint has {key}={metadata[key]!r}, expected {key}={wanted!r}")
    try:
        model = build_model(metadata["kind"], dict(metadata["model"]))
        model.load_state_dict(payload["state_dict"])
    except (TypeError, ValueError, RuntimeError, KeyError) as exc:
        raise ValueError(f"{path}: checkpoint weights do not fit its model metadata ({exc})") from exc
    model.eval()
    return model, metadata


# --------------------------------------------------------------------------- training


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


def _show_progress(progress: bool | None) -> bool:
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
    if dataset.metadata["sizes"]["val"] < 1:
        raise ValueError(f"{dataset_path}: the dataset has no validation split")
    lengths = torch.tensor(dataset.metadata["segment_lengths"], dtype=torch.float32)
    train, val = _tensors(dataset.split("train")), _tensors(dataset.split("val"))
    test = _tensors(dataset.split("test")) if dataset.metadata["sizes"]["test"] > 0 else None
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

    from ikrl import __version__

    if not _is_int(seed) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    seed = int(seed)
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
            for row in history if logger is not None else ():  # the new run's metrics cover the whole history
                logger.log_metrics({k: v for k, v in row.items() if k != "epoch"}, step=row["epoch"])
        bar = tqdm(total=config.num_epochs, initial=start_epoch, disable=not _show_progress(progress),
                   file=sys.stderr, desc=f"{config.kind} N={config.n_joints}", mininterval=1.0)  # fmt: skip
        try:
            for epoch in range(start_epoch, config.num_epochs):
                order = torch.randperm(n_train, generator=generator) if config.shuffle else None
                sums: dict[str, torch.Tensor] = {}
                for start in starts:
                    index = slice(start, start + config.batch_size)
                    batch = train.rows(index if order is None else order[index])
                    loss, terms = objective(model, batch, config, lengths, generator)
                    _check_finite(terms, epoch, "train")
                    optimizer.zero_grad(set_to_none=True)
                    loss.backward()
                    optimizer.step()
                    weight = len(batch) / n_train
                    for k, v in terms.items():
                        sums[k] = sums.get(k, 0.0) + v.detach() * weight
                bar.update(1)
                checkpointing = resume is not None and checkpoint_interval > 0
                if checkpointing:
                    write_progress(resume, epoch + 1)
                if epoch % config.val_interval == 0 or epoch == last_epoch:
                    val_terms = evaluate_model(model, val, config, lengths)
                    _check_finite(val_terms, epoch, "val")
                    row = {"epoch": epoch, **{f"train_{k}": float(v) for k, v in sums.items()},
                           **{f"val_{k}": v for k, v in val_terms.items()}}  # fmt: skip
                    history.append(row)
                    if logger is not None:
                        logger.log_metrics({k: v for k, v in row.items() if k != "epoch"}, step=epoch)
                    if val_terms["loss"] < best_val:
                        best_val, best_epoch = val_terms["loss"], epoch
                        best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
                    bar.set_postfix(val_loss=f"{val_terms['loss']:.4f}", best=f"{best_val:.4f}", refresh=False)
                if checkpointing and (epoch + 1) % checkpoint_interval == 0 and epoch != last_epoch:
                    latent_resume.save(resume, run_identity, model=model, optimizer=optimizer, generator=generator,
                                       epochs_done=epoch + 1, history=history, best_val=best_val,
                                       best_epoch=best_epoch, best_state=best_state)  # fmt: skip
        finally:
            bar.close()

        last_val = history[-1]
        base = {
            "kind": config.kind,
            "n_joints": config.n_joints,
            "latent_dim": config.latent_dim,
            "loss": config.loss,
            "seed": seed,
            "model": dict(model.hparams),
            "config": config.to_dict(),
            "dataset": dataset.metadata,
            "dataset_path": str(dataset_path),
            "ikrl_version": __version__,
            "torch_version": str(torch.__version__),
        }

        def finish(role: str, epoch: int, val_terms: Mapping[str, float]) -> dict[str, Any]:
            test_terms = evaluate_model(model, test, config, lengths) if test is not None else {}
            metadata = {**base, "role": role, "epoch": epoch, "val_loss": val_terms["val_loss"],
                        "val_distance": val_terms["val_distance"], "test_loss": test_terms.get("loss"),
                        "test_distance": test_terms.get("distance")}  # fmt: skip
            save_checkpoint(out_dir / f"{role}.pt", model, metadata)
            return metadata

        finish("last", last_val["epoch"], last_val)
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
