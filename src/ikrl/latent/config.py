"""The hyperparameters of one latent-model run: :class:`LatentConfig` (thesis Table 9.2) and its checks.

A config is frozen and validated on construction: every field is checked (ValueError naming
``LatentConfig.<field>`` and the value), numpy scalars become plain Python, hidden sizes become
tuples, so :meth:`LatentConfig.to_dict` is plain data for YAML, MLflow params, checkpoint
metadata and the identity of a resume state. :meth:`LatentConfig.thesis` gives the settings of
one experiment of docs/thesis.md §6.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ikrl.data import MODES, TARGET_MODES
from ikrl.latent.kinds import LATENT_KINDS, latent_kind
from ikrl.latent.models import ACTIVATIONS, FEATURES, LatentModel
from ikrl.validation import (
    is_int,
    require_bool,
    require_choice,
    require_int,
    require_known_keys,
    require_layer_sizes,
    require_real,
)

KINDS = tuple(LATENT_KINDS)
LOSSES = ("distance", "imitation")
PRECISIONS = ("float32", "bfloat16")

THESIS_IMITATION_WEIGHT = 0.01


@dataclass(frozen=True)
class LatentConfig:
    """Hyperparameters of one latent-model run; defaults are Table 9.2 (the VAE).

    Model
        kind: a name of ``ikrl.latent.kinds.LATENT_KINDS``: "vae" (the conditional VAE) or
            "supervised" (the regressor).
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
        for f in dataclasses.fields(self):  # numpy scalars become plain Python
            value = getattr(self, f.name)
            if isinstance(value, np.integer) and not isinstance(value, np.bool_):
                object.__setattr__(self, f.name, int(value))
            elif isinstance(value, np.floating):
                object.__setattr__(self, f.name, float(value))
        for name in self._TUPLE_FIELDS:
            sizes = require_layer_sizes(f"LatentConfig.{name}", getattr(self, name), non_empty=True)
            object.__setattr__(self, name, sizes)
        choices = {"kind": KINDS, "loss": LOSSES, "activation": tuple(ACTIVATIONS), "dataset_mode": MODES,
                   "target_mode": TARGET_MODES, "features": FEATURES, "precision": PRECISIONS}  # fmt: skip
        for name, allowed in choices.items():
            require_choice(f"LatentConfig.{name}", getattr(self, name), allowed)
        for name, low in {"n_joints": 1, "num_epochs": 1, "val_interval": 1, "batch_size": 1}.items():
            require_int(f"LatentConfig.{name}", getattr(self, name), low)
        if latent_kind(self.kind).has_latent_dim:
            if not is_int(self.latent_dim) or self.latent_dim < 1:
                raise ValueError(
                    f"LatentConfig.latent_dim must be an int >= 1 for kind {self.kind!r}, got {self.latent_dim!r}"
                )
        elif self.latent_dim not in (None, 0):
            raise ValueError(f"LatentConfig.latent_dim must be None for kind {self.kind!r}, got {self.latent_dim!r}")
        else:
            object.__setattr__(self, "latent_dim", None)
        bounds = {"learning_rate": {"greater_than": 0}, "action_min": {}, "action_max": {},
                  "kl_loss_weight": {"at_least": 0}, "reconstruction_loss_weight": {"at_least": 0},
                  "distance_loss_weight": {"at_least": 0}, "imitation_loss_weight": {"at_least": 0}}  # fmt: skip
        for name, bound in bounds.items():
            value = require_real(f"LatentConfig.{name}", getattr(self, name),
                                 greater_than=bound.get("greater_than"), at_least=bound.get("at_least"))  # fmt: skip
            object.__setattr__(self, name, value)
        if not self.action_min < self.action_max:
            raise ValueError(f"LatentConfig.action_min must be < action_max, got {self.action_min}, {self.action_max}")
        for name in ("shuffle", "postprocess"):
            object.__setattr__(self, name, require_bool(f"LatentConfig.{name}", getattr(self, name)))
        require_int("LatentConfig.num_threads", self.num_threads, 1, allow_none=True)
        if self.loss == "imitation" and self.target_mode != "action":
            raise ValueError(
                "LatentConfig.loss 'imitation' needs action labels: target_mode must be 'action', "
                f"got {self.target_mode!r}"
            )

    @classmethod
    def thesis(
        cls, kind: str, n_joints: int, latent_dim: int | None = None, loss: str = "distance", **overrides: Any
    ) -> LatentConfig:
        """The thesis's settings for one experiment of docs/thesis.md §6.

        Table 9.2, then the kind's ``thesis_settings`` (``ikrl.latent.kinds``; supervised: lr 0.0015,
        3001 epochs). ``loss="imitation"``: target mode "action" and imitation weight 0.01.
        ``overrides`` go last.
        """
        settings: dict[str, Any] = {"kind": kind, "n_joints": n_joints, "latent_dim": latent_dim, "loss": loss}
        if isinstance(kind, str) and kind in LATENT_KINDS:  # another value: refused by the checks, naming it
            settings.update(LATENT_KINDS[kind].thesis_settings)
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
        fields = require_known_keys("LatentConfig", data, [f.name for f in dataclasses.fields(cls)])
        if "n_joints" not in fields:
            raise ValueError("LatentConfig needs 'n_joints'")
        return cls(**fields)

    def build_model(self) -> LatentModel:
        """A freshly initialised model of this config's kind (uses torch's global generator)."""
        return latent_kind(self.kind).model_class.from_config(self)
