"""The latent model kinds: one :class:`LatentKind` record per kind, in :data:`LATENT_KINDS`.

A kind's name (``"vae"``, ``"supervised"``) is what a config's ``latent.experiments[].kind``, the
``--kind`` flag of ``ikrl train-latent``, a checkpoint's ``metadata["kind"]``, a results path and a
Table 5.1 row carry. Everything that differs between kinds is read from its record: the model class,
what the training objective reads of the model's output, whether the model has a latent dimension,
the thesis's settings of the kind, the SAC actor that acts through the frozen model and the numpy
form of that actor's deterministic map (``ikrl.sac.numpy_acting``). Adding a kind is adding a record
here (and its classes); CONTRIBUTING.md has the recipe.

The code pieces are named ``"module:attribute"`` and imported on first use, so reading the registry
(the CLI's choices, the workflow's grid) imports neither torch nor the SAC layer, and the latent layer
does not import the SAC layer above it.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ikrl.latent.models import LatentModel


def _resolve(reference: str) -> Any:
    """The object a ``"module:attribute"`` reference names."""
    module, _, attribute = reference.partition(":")
    return getattr(importlib.import_module(module), attribute)


@dataclass(frozen=True, eq=False)
class LatentKind:
    """One kind of latent action model and the pieces that go with it.

    ``name``: the kind's name in configs, flags, checkpoints, paths and tables.
    ``has_latent_dim``: whether the model has a latent dimension (the VAE's ``latent_dim``: a config
    must give it, a population draws the reparameterisation noise of that size, and its SAC actor samples
    in that space); without one, ``latent_dim`` is None in configs and checkpoints (0 in paths and flags).
    ``acting_network``: the model's submodule the SAC actor acts through (the numpy form views its weights).
    ``thesis_settings``: ``LatentConfig`` fields the thesis set for this kind over Table 9.2's.
    The ``*_ref`` fields name the code, each resolved by the property of the same name without ``_ref``:

    * ``model_class``: the ``nn.Module`` (``kind`` attribute = ``name``, built from its checkpoint's
      ``metadata["model"]`` as ``model_class(**hparams)``, from a config by ``model_class.from_config``);
    * ``objective_outputs``: ``(model, target, ee, q, draw_noise) -> ModelOutputs``, what the objective
      (``ikrl.latent.objective``) reads of the model;
    * ``actor_class``: the SAC actor (``ikrl.sac.latent_actors``) around the frozen model;
    * ``numpy_form``: ``(model, scale) -> NumpyFrozenModel``, the actor's ``env_action`` in numpy.
    """

    name: str
    has_latent_dim: bool
    model_class_ref: str
    objective_outputs_ref: str
    actor_class_ref: str
    numpy_form_ref: str
    acting_network: str
    thesis_settings: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "thesis_settings", MappingProxyType(dict(self.thesis_settings)))

    @cached_property
    def model_class(self) -> type[LatentModel]:
        return _resolve(self.model_class_ref)

    @cached_property
    def objective_outputs(self) -> Any:
        return _resolve(self.objective_outputs_ref)

    @cached_property
    def actor_class(self) -> type:
        return _resolve(self.actor_class_ref)

    @cached_property
    def numpy_form(self) -> Any:
        return _resolve(self.numpy_form_ref)


LATENT_KINDS: dict[str, LatentKind] = {
    kind.name: kind
    for kind in (
        LatentKind(
            name="vae",
            has_latent_dim=True,
            model_class_ref="ikrl.latent.models:CVAE",
            objective_outputs_ref="ikrl.latent.models:vae_outputs",
            actor_class_ref="ikrl.sac.latent_actors:LatentActor",
            numpy_form_ref="ikrl.sac.latent_actors:vae_numpy_form",
            acting_network="decoder",
        ),
        LatentKind(
            name="supervised",
            has_latent_dim=False,
            model_class_ref="ikrl.latent.models:Regressor",
            objective_outputs_ref="ikrl.latent.models:regressor_outputs",
            actor_class_ref="ikrl.sac.latent_actors:SuperActor",
            numpy_form_ref="ikrl.sac.latent_actors:regressor_numpy_form",
            acting_network="net",
            thesis_settings={"learning_rate": 0.0015, "num_epochs": 3001},
        ),
    )
}
"""Every latent model kind, by name (the order of the CLI's and the config schema's lists)."""


def latent_kind(name: str) -> LatentKind:
    """The record of kind ``name``; ValueError naming the known kinds for any other."""
    try:
        return LATENT_KINDS[name]
    except (KeyError, TypeError):  # TypeError: an unhashable value from a malformed file
        known = " or ".join(repr(k) for k in LATENT_KINDS)
        raise ValueError(f"unknown latent model kind {name!r}; expected {known}") from None


def has_latent_dim(name: str) -> bool:
    """Whether kind ``name`` has a latent dimension; False for a name that is no kind (its checks name it)."""
    kind = LATENT_KINDS.get(name) if isinstance(name, str) else None
    return kind is not None and kind.has_latent_dim
