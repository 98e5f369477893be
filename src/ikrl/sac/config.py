"""Every SAC hyperparameter in one typed, frozen object (thesis Table 9.3).

The defaults are Table 9.3's values and Alg. 1's schedule, with one exception taken on
purpose (docs/thesis.md §8.4): ``target_entropy`` defaults to ``"auto"`` (= minus the dimension of
what the policy samples) instead of the thesis's -40 for every action size.
``SACConfig.thesis()`` is Table 9.3 verbatim, -40 included.

``to_dict`` / ``from_dict`` round-trip through plain Python types (lists, not tuples),
so a config can live in YAML, an MLflow run or a ``weights_only`` checkpoint;
``from_dict`` refuses unknown keys and wrong types with a message naming the key.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ikrl.validation import (
    is_real,
    require_bool,
    require_choice,
    require_int,
    require_known_keys,
    require_layer_sizes,
    require_real,
)

if TYPE_CHECKING:
    import torch

SCHEDULES = ("episode", "step")
ACTIVATIONS = ("relu", "tanh", "elu", "leaky_relu")
BOOTSTRAP_MASKS = ("terminated", "thesis_done")
EXPLORATIONS = ("sample", "mean")
RELABEL_STRATEGIES = ("future",)
CRITIC_FEATURES = ("none", "kinematic", "learned")
MODEL_INPUTS = ("action", "next_angles")

THESIS_TARGET_ENTROPY = -40.0


@dataclass(frozen=True)
class SACConfig:
    """Hyperparameters of one SAC run.

    Networks
        actor_hidden: hidden layer sizes of the policy MLP (Table 9.3: [128, 128]).
        critic_hidden: hidden layer sizes of each of the twin Q MLPs. The thesis states one
            architecture only, the actor's; the critics mirror it ([128, 128]). Set [256, 256]
            for the usual SAC critics.
        activation: hidden activation of both (Table 9.3: ReLU).
        critic_features: "none" (the thesis's: the critics see concat(s, a)), "kinematic" or "learned" (not in
            the thesis): they also see the end effector the action puts the arm at and its offset to the target,
            computed by the arm's forward kinematics ("kinematic") or predicted by a forward model learned from
            the replay data ("learned"; ``ikrl.sac.critic_features``); the actor is unchanged.
        model_hidden: "learned" only: hidden layer sizes of the forward model's ReLU MLP ([128, 128]).
        model_input: "learned" only: what the forward model sees, "action" (the pose and the action; it predicts
            the end effector's move) or "next_angles" (cos and sin of the angles after the action, the
            environment's action map; it predicts the end effector there, a linear function of them).
        log_std_min, log_std_max: bounds of the policy's log standard deviation. The raw
            output is mapped smoothly into them, ``min + (max - min) * (tanh(x) + 1) / 2``
            (no dead gradient as with a hard clamp).
        latent_scale: LatentActor only: the policy's squashed output y in (-1, 1)^d becomes the
            latent z = latent_scale * y fed to the frozen decoder (1.0: the thesis's tanh range;
            the VAE's prior N(0, I) puts about 68 % of its mass per dimension inside it).

    Optimisation (Table 9.3)
        lr_q, lr_actor, lr_alpha: Adam learning rates of the critics, the policy, log alpha.
        lr_model: Adam learning rate of the forward model (critic_features "learned"; 1e-3).
        init_alpha: initial temperature alpha.
        learn_alpha: learn log alpha toward ``target_entropy`` (eq. 3.24); else alpha stays fixed.
        target_entropy: a number, or "auto" = -(dimension of what the policy samples).
        gamma: discount. tau: soft target-update rate. batch_size: minibatch size.
        buffer_size: replay capacity ("buffer limit"). start_buffer_size: no update until the
            buffer holds *more* than this many transitions.

    Schedule
        schedule: "episode" (Alg. 1, the thesis's: after each episode, once the buffer holds
            more than ``start_buffer_size`` transitions, ``train_iterations`` updates) or "step"
            (the usual SAC schedule: every ``update_every`` env steps, ``gradient_steps`` updates).
        n_episodes: episodes to run (one epoch = one episode, Table 9.3: 5000).
        max_env_steps: optional cap on env steps; the run stops at whichever limit comes first
            (the episode in progress is cut and recorded).
        random_steps: the first ``random_steps`` env steps act uniformly at random (0: thesis).

    Ablations of the thesis code and goal relabelling (off by default; the thesis config leaves them off)
        bootstrap_mask: "terminated" (the bootstrap is cut where s' is a success, eq. 3.21) or
            "thesis_done", the thesis code's defect (docs/thesis.md §8.1): the bootstrap multiplied by done,
            so only a transition that ends its episode (success or the step limit) bootstraps and
            every other one is myopic. For the ablation only; never the default.
        exploration: "sample" (act with a sample of the policy while training) or "mean", the
            thesis code's other defect (docs/thesis.md §8.2): act with the policy's mean (tanh(mu) through
            the actor's head), the sample still drawn for the log-probability the history records.
        relabel: None, or hindsight goal relabelling ``{"strategy": "future", "k": 4}``: each
            sampled transition, with probability k / (k + 1), gets as its target the end effector
            reached after a transition of the same episode at or after it (uniform over those),
            with reward (eq. 4.2) and ``terminated`` recomputed for that target
            (``ikrl.sac.relabel``). Needs ``bootstrap_mask="terminated"``.

    Runtime
        device: where population training (``ikrl.sac.population``: every workflow job) computes:
            "cpu" (default), or "cuda" / "cuda:<index>" for a GPU torch can see (checked when the
            trainer starts). The replay buffers, the environments and each seed's random streams stay
            on the CPU, so a seed draws the same on either; float results differ across devices at
            rounding level. The single-seed trainer (``train_sac``) runs on the CPU only.
        torch_threads: ``torch.set_num_threads`` during training (jobs run 2 per 2 cores).
        flush_denormal: flush denormal floats to zero while an episode runs
            (``torch.set_flush_denormal``). Adam's first moment of a weight whose gradient is
            exactly 0 (a dead ReLU unit) decays geometrically into the denormal range, where CPU
            arithmetic is slow. Changes results only below 1e-38.
    """

    # networks
    actor_hidden: tuple[int, ...] = (128, 128)
    critic_hidden: tuple[int, ...] = (128, 128)
    activation: str = "relu"
    critic_features: str = "none"
    model_hidden: tuple[int, ...] = (128, 128)
    model_input: str = "action"
    log_std_min: float = -5.0
    log_std_max: float = 2.0
    latent_scale: float = 1.0
    # optimisation
    lr_q: float = 1e-3
    lr_actor: float = 5e-4
    lr_alpha: float = 1e-3
    lr_model: float = 1e-3
    init_alpha: float = 0.01
    learn_alpha: bool = True
    target_entropy: float | str = "auto"
    gamma: float = 0.98
    tau: float = 0.01
    batch_size: int = 32
    buffer_size: int = 50_000
    start_buffer_size: int = 1000
    # schedule
    schedule: str = "episode"
    train_iterations: int = 20
    update_every: int = 1
    gradient_steps: int = 1
    n_episodes: int = 5000
    max_env_steps: int | None = None
    random_steps: int = 0
    # ablations and relabelling
    bootstrap_mask: str = "terminated"
    exploration: str = "sample"
    relabel: Relabel | None = None
    # runtime
    device: str = "cpu"
    torch_threads: int | None = 1
    flush_denormal: bool = True

    _TUPLE_FIELDS = ("actor_hidden", "critic_hidden", "model_hidden")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # numpy scalars (e.g. from a sweep) become plain Python
            value = getattr(self, f.name)
            if isinstance(value, np.integer) and not isinstance(value, np.bool_):
                object.__setattr__(self, f.name, int(value))
            elif isinstance(value, np.floating):
                object.__setattr__(self, f.name, float(value))
        for name in self._TUPLE_FIELDS:
            object.__setattr__(self, name, require_layer_sizes(f"SACConfig.{name}", getattr(self, name)))
        for name, choices in (("activation", ACTIVATIONS), ("bootstrap_mask", BOOTSTRAP_MASKS),
                              ("exploration", EXPLORATIONS), ("critic_features", CRITIC_FEATURES),
                              ("model_input", MODEL_INPUTS)):  # fmt: skip
            require_choice(f"SACConfig.{name}", getattr(self, name), choices)
        if self.model_input != "action" and self.critic_features != "learned":
            raise ValueError(
                f"SACConfig.model_input {self.model_input!r} needs critic_features 'learned' (the forward model's "
                f"input), got critic_features {self.critic_features!r}"
            )
        if isinstance(self.relabel, Mapping):
            object.__setattr__(self, "relabel", Relabel.from_dict(self.relabel))
        if self.relabel is not None and not isinstance(self.relabel, Relabel):
            raise ValueError(
                f"SACConfig.relabel must be null or a mapping like {{'strategy': 'future', 'k': 4}}, got {self.relabel!r}"
            )
        if self.relabel is not None and self.bootstrap_mask != "terminated":
            raise ValueError(
                "SACConfig.relabel needs bootstrap_mask 'terminated' (a relabelled success must cut the bootstrap)"
            )
        if not isinstance(self.device, str) or not re.fullmatch(r"cpu|cuda(:\d+)?", self.device):
            raise ValueError(f"SACConfig.device must be 'cpu', 'cuda' or 'cuda:<index>', got {self.device!r}")
        require_choice("SACConfig.schedule", self.schedule, SCHEDULES)
        # checked, not converted: the config keeps the numbers it was given (its to_dict is the run's identity)
        for name in ("log_std_min", "log_std_max", "gamma", "tau"):
            require_real(f"SACConfig.{name}", getattr(self, name))
        if not self.log_std_min < self.log_std_max:
            raise ValueError(
                f"SACConfig.log_std_min must be < log_std_max, got {self.log_std_min} >= {self.log_std_max}"
            )
        for name in ("latent_scale", "lr_q", "lr_actor", "lr_alpha", "lr_model", "init_alpha"):
            require_real(f"SACConfig.{name}", getattr(self, name), greater_than=0)
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"SACConfig.gamma must lie in [0, 1], got {self.gamma}")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"SACConfig.tau must lie in (0, 1], got {self.tau}")
        for name in ("learn_alpha", "flush_denormal"):
            object.__setattr__(self, name, require_bool(f"SACConfig.{name}", getattr(self, name)))
        if isinstance(self.target_entropy, str):
            if self.target_entropy != "auto":
                raise ValueError(f"SACConfig.target_entropy must be a number or 'auto', got {self.target_entropy!r}")
        elif not is_real(self.target_entropy) or not math.isfinite(self.target_entropy):
            raise ValueError(f"SACConfig.target_entropy must be a finite number or 'auto', got {self.target_entropy!r}")
        minimum = {"batch_size": 1, "buffer_size": 1, "start_buffer_size": 0, "train_iterations": 0,
                   "update_every": 1, "gradient_steps": 0, "n_episodes": 1, "random_steps": 0}  # fmt: skip
        for name, low in minimum.items():
            require_int(f"SACConfig.{name}", getattr(self, name), low)
        for name in ("max_env_steps", "torch_threads"):
            require_int(f"SACConfig.{name}", getattr(self, name), 1, allow_none=True)
        if self.batch_size > self.buffer_size:
            raise ValueError(f"SACConfig.batch_size ({self.batch_size}) exceeds buffer_size ({self.buffer_size})")

    @classmethod
    def thesis(cls, **overrides: Any) -> SACConfig:
        """Table 9.3 verbatim (target entropy -40, the episode schedule), with ``overrides``."""
        return cls(**{"target_entropy": THESIS_TARGET_ENTROPY, "schedule": "episode", **overrides})

    def resolve_target_entropy(self, output_dim: int) -> float:
        """The number behind ``target_entropy``: "auto" is -(dimension of what the policy samples)."""
        return -float(output_dim) if self.target_entropy == "auto" else float(self.target_entropy)

    def torch_device(self) -> torch.device:
        """``device`` as a ``torch.device``; ValueError naming the key when torch sees no such GPU."""
        import torch

        device = torch.device(self.device)
        if device.type == "cuda":
            count = torch.cuda.device_count() if torch.cuda.is_available() else 0
            if (device.index or 0) >= count:
                raise ValueError(
                    f"SACConfig.device is {self.device!r}, but torch sees {count} GPU(s) "
                    f"(torch {torch.__version__}, CUDA build: {torch.version.cuda or 'no'}); use device 'cpu'"
                )
        return device

    def replace(self, **changes: Any) -> SACConfig:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain Python values (tuples as lists), e.g. for YAML, MLflow params or a checkpoint."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, tuple):
                value = list(value)
            elif isinstance(value, Relabel):
                value = value.to_dict()
            out[f.name] = value
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SACConfig:
        """Inverse of ``to_dict``; missing keys take their defaults, unknown keys are refused."""
        return cls(**require_known_keys("SACConfig", data, [f.name for f in dataclasses.fields(cls)]))


@dataclass(frozen=True)
class Relabel:
    """Hindsight goal relabelling (``SACConfig.relabel``): which later goal, and how often.

    strategy: "future" (a goal the arm reached at or after the transition, in its episode).
    k: relabelled goals per original one; a sampled transition is relabelled with probability k / (k + 1).
    """

    strategy: str = "future"
    k: int = 4

    def __post_init__(self) -> None:
        require_choice("SACConfig.relabel.strategy", self.strategy, RELABEL_STRATEGIES)
        object.__setattr__(self, "k", require_int("SACConfig.relabel.k", self.k, 1))

    @property
    def probability(self) -> float:
        return self.k / (self.k + 1)

    def to_dict(self) -> dict[str, Any]:
        return {"strategy": self.strategy, "k": self.k}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Relabel:
        return cls(**require_known_keys("SACConfig.relabel", data, ["strategy", "k"]))
