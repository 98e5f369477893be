"""The SAC variants of the thesis (Table 6.1 rows), and which latent model each one acts through.

One registry, read by the CLI, the workflow, the tables and the figures. Adding a variant is
adding a line here (and, for a new actor type, a class registered with
``ikrl.sac.register_actor``). A variant may change SAC hyperparameters (``sac_overrides``):
the thesis code's defects as ablations (docs/thesis.md §8.1-8.2), discounts, the target entropy, and
goal relabelling (HER, ``ikrl.sac.relabel``). They apply over the config's
``sac.hyperparameters`` (``sac_config``), so ``baseline_gamma0`` has gamma 0 whatever the config says.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

HER = {"relabel": {"strategy": "future", "k": 4}}


@dataclass(frozen=True)
class PolicyVariant:
    """One SAC variant.

    ``actor``: the checkpoint's actor type ("gaussian", "latent", "super"). For the latent ones,
    ``latent_kind`` / ``loss`` / ``latent_dim`` name the latent-model group of Table 5.1 whose
    selected checkpoint the actor freezes (``latent_kind``: a name of ``ikrl.latent.kinds.LATENT_KINDS``,
    whose record's actor class has this ``actor`` type; ``latent_dim`` None for a kind without one, the
    supervised regressor).
    """

    name: str
    label: str
    actor: str
    latent_kind: str | None = None
    loss: str | None = None
    latent_dim: int | None = None
    sac_overrides: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "sac_overrides", MappingProxyType(dict(self.sac_overrides)))

    @property
    def uses_latent_model(self) -> bool:
        return self.latent_kind is not None

    def with_overrides(self, name: str, label: str, **sac_overrides: Any) -> PolicyVariant:
        """This variant's actor and latent model, with more SAC hyperparameters."""
        return PolicyVariant(name, label, self.actor, self.latent_kind, self.loss, self.latent_dim,
                             {**self.sac_overrides, **sac_overrides})  # fmt: skip


_BASELINE = PolicyVariant("baseline", "baseline", "gaussian")
_LATENT_4 = PolicyVariant("latent_4", "latent 4", "latent", "vae", "distance", 4)
# The thesis's latent and supervised rows of Table 6.1: each acts through a frozen Table 5.1 model.
THESIS_LATENT_ROWS = (
    PolicyVariant("latent_2", "latent 2", "latent", "vae", "distance", 2),
    _LATENT_4,
    PolicyVariant("latent_8", "latent 8", "latent", "vae", "distance", 8),
    PolicyVariant("latent_imitation_4", "latent imitation 4", "latent", "vae", "imitation", 4),
    PolicyVariant("super_distance", "super distance", "super", "supervised", "distance"),
    PolicyVariant("super_imitation", "super imitation", "super", "supervised", "imitation"),
)
# A sound agent (not in the thesis; docs/findings.md): goal relabelling with a myopic critic, and with the
# kinematic critic besides, or with a critic that learns the next end effector from its replay data.
# Suffix -> (label suffix, SAC overrides); the baseline and every latent row get each.
SOUND_AGENT = {
    "her_gamma0": ("+ HER, gamma 0", {**HER, "gamma": 0.0}),
    "her_gamma0_kinematic": ("+ HER, gamma 0, kinematic critic", {**HER, "gamma": 0.0, "critic_features": "kinematic"}),
    "her_gamma0_learned": ("+ HER, gamma 0, learned-model critic", {**HER, "gamma": 0.0, "critic_features": "learned"}),
}


def _sound(row: PolicyVariant) -> tuple[PolicyVariant, ...]:
    return tuple(
        row.with_overrides(f"{row.name}_{suffix}", f"{row.label} {label}", **overrides)
        for suffix, (label, overrides) in SOUND_AGENT.items()
    )


POLICY_VARIANTS: dict[str, PolicyVariant] = {
    v.name: v
    for v in (
        _BASELINE,
        *THESIS_LATENT_ROWS,
        # goal relabelling: not in the thesis
        _BASELINE.with_overrides("baseline_her", "baseline + HER", **HER),
        _LATENT_4.with_overrides("latent_4_her", "latent 4 + HER", **HER),
        # baseline_her_gamma0, baseline_her_gamma0_kinematic and baseline_her_gamma0_learned (the kinematic critic
        # and the learned forward model's: ikrl.sac.critic_features), and each latent row with the same agent:
        # the thesis's question asked of a sound agent
        *(variant for row in (_BASELINE, *THESIS_LATENT_ROWS) for variant in _sound(row)),
        # candidates for N = 20, where baseline_her_gamma0's critic has not seen the actions it should take (docs/findings.md)
        _BASELINE.with_overrides("baseline_her_gamma05", "baseline + HER, gamma 0.5", **HER, gamma=0.5),
        _BASELINE.with_overrides(
            "baseline_her_gamma0_entropy_auto",
            "baseline + HER, gamma 0, target entropy auto",
            **HER,
            gamma=0.0,
            target_entropy="auto",
        ),
        _BASELINE.with_overrides("baseline_kinematic", "baseline, kinematic critic", critic_features="kinematic"),
        # the learned forward model on cos and sin of the angles after the action (SACConfig.model_input)
        _BASELINE.with_overrides(
            "baseline_her_gamma0_learned_angles",
            "baseline + HER, gamma 0, learned-model critic on the next angles",
            **HER,
            gamma=0.0,
            critic_features="learned",
            model_input="next_angles",
        ),
        # ablations at the thesis protocol: what the thesis code did differently (docs/thesis.md §8)
        _BASELINE.with_overrides("baseline_thesis_done", "baseline, thesis done mask", bootstrap_mask="thesis_done"),
        _BASELINE.with_overrides("baseline_mean_acting", "baseline, acting with the mean", exploration="mean"),
        _BASELINE.with_overrides("baseline_gamma0", "baseline, gamma 0", gamma=0.0),
        _BASELINE.with_overrides("baseline_gamma05", "baseline, gamma 0.5", gamma=0.5),
        _BASELINE.with_overrides("baseline_gamma09", "baseline, gamma 0.9", gamma=0.9),
        _BASELINE.with_overrides("baseline_entropy_auto", "baseline, target entropy auto", target_entropy="auto"),
    )
}


def policy_variant(name: str) -> PolicyVariant:
    try:
        return POLICY_VARIANTS[name]
    except KeyError:
        raise ValueError(f"unknown SAC variant {name!r}; known: {sorted(POLICY_VARIANTS)}") from None


def matching_baseline(variant: str | PolicyVariant) -> str | None:
    """The plain-actor variant that trains exactly as ``variant`` does but moves every joint itself: the
    baseline a latent or supervised row is judged against (``latent_4`` -> ``baseline``, ``latent_4_her_gamma0``
    -> ``baseline_her_gamma0``). None for a variant that acts without a latent model, or with no such baseline."""
    v = variant if isinstance(variant, PolicyVariant) else policy_variant(variant)
    if not v.uses_latent_model:
        return None
    matches = [b.name for b in POLICY_VARIANTS.values()
               if b.actor == _BASELINE.actor and not b.uses_latent_model and b.sac_overrides == v.sac_overrides]  # fmt: skip
    return matches[0] if matches else None


def thesis_row(variant: str | PolicyVariant) -> str:
    """The thesis's Table 6.1 row that ``variant`` acts as: the row with the same actor and latent model, whatever
    the SAC settings (``latent_4_her_gamma0`` -> ``latent_4``, ``baseline_her_gamma0_kinematic`` -> ``baseline``)."""
    v = variant if isinstance(variant, PolicyVariant) else policy_variant(variant)
    for row in (_BASELINE, *THESIS_LATENT_ROWS):
        if (row.actor, row.latent_kind, row.loss, row.latent_dim) == (v.actor, v.latent_kind, v.loss, v.latent_dim):
            return row.name
    raise ValueError(f"SAC variant {v.name!r} acts as no row of the thesis's Table 6.1")


def sac_config(variant: str | PolicyVariant, hyperparameters: Mapping[str, Any]):
    """The ``SACConfig`` a variant trains with: ``hyperparameters`` (a config's ``sac.hyperparameters``),
    then the variant's own ``sac_overrides`` over them. ValueError naming the variant on a bad value."""
    from ikrl.sac.config import SACConfig

    v = variant if isinstance(variant, PolicyVariant) else policy_variant(variant)
    try:
        return SACConfig.from_dict({**hyperparameters, **v.sac_overrides})
    except ValueError as error:
        raise ValueError(f"SAC variant {v.name!r}: {error}") from None


def selected_checkpoint(table_path: str | os.PathLike, variant: PolicyVariant, n_joints: int) -> str:
    """The checkpoint Table 5.1 (``reports/<config>/table_5_1.csv``) selected for ``variant`` at N = ``n_joints``.

    ValueError naming the table when it has no row, or more than one, for the variant's
    (kind, loss, N, latent dim).
    """
    rows = _selection_rows(table_path, variant, n_joints)
    what = f"kind={variant.latent_kind}, loss={variant.loss}, N={n_joints}, latent_dim={variant.latent_dim}"
    if len(rows) != 1:
        found = "no row" if rows.empty else f"{len(rows)} rows"
        raise ValueError(f"{table_path} has {found} for {what} (needed by SAC variant {variant.name!r})")
    return str(rows["checkpoint"].iloc[0])


def has_selection(table_path: str | os.PathLike, variant: PolicyVariant, n_joints: int) -> bool:
    """Whether Table 5.1 at ``table_path`` has a row (one or more) for ``variant``'s model at N = ``n_joints``."""
    return not _selection_rows(table_path, variant, n_joints).empty


def _selection_rows(table_path: str | os.PathLike, variant: PolicyVariant, n_joints: int):
    """Table 5.1's rows for the variant's (kind, loss, N, latent dim)."""
    from ikrl.io import read_table

    if not variant.uses_latent_model:
        raise ValueError(f"SAC variant {variant.name!r} uses no latent model")
    table = read_table(table_path, ("kind", "loss", "n_joints", "latent_dim", "checkpoint"), what="Table 5.1")
    dims = table["latent_dim"]
    same_dim = dims.isna() if variant.latent_dim is None else (dims == variant.latent_dim)
    return table[
        (table["kind"] == variant.latent_kind)
        & (table["loss"] == variant.loss)
        & (table["n_joints"] == n_joints)
        & same_dim
    ]
