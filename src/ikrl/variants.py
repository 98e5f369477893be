"""The SAC variants of the thesis (Table 6.1 rows), and which latent model each one acts through.

One registry, read by the CLI, the workflow, the tables and the figures. Adding a variant is
adding a line here (and, for a new actor type, a class registered with
``ikrl.sac.register_actor``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass


@dataclass(frozen=True)
class PolicyVariant:
    """One SAC variant.

    ``actor``: the checkpoint's actor type ("gaussian", "latent", "super"). For the latent ones,
    ``latent_kind`` / ``loss`` / ``latent_dim`` name the latent-model group of Table 5.1 whose
    selected checkpoint the actor freezes (``latent_dim`` None for the supervised regressor).
    """

    name: str
    label: str
    actor: str
    latent_kind: str | None = None
    loss: str | None = None
    latent_dim: int | None = None

    @property
    def uses_latent_model(self) -> bool:
        return self.latent_kind is not None


POLICY_VARIANTS: dict[str, PolicyVariant] = {
    v.name: v
    for v in (
        PolicyVariant("baseline", "baseline", "gaussian"),
        PolicyVariant("latent_2", "latent 2", "latent", "vae", "distance", 2),
        PolicyVariant("latent_4", "latent 4", "latent", "vae", "distance", 4),
        PolicyVariant("latent_8", "latent 8", "latent", "vae", "distance", 8),
        PolicyVariant("latent_imitation_4", "latent imitation 4", "latent", "vae", "imitation", 4),
        PolicyVariant("super_distance", "super distance", "super", "supervised", "distance"),
        PolicyVariant("super_imitation", "super imitation", "super", "supervised", "imitation"),
    )
}


def policy_variant(name: str) -> PolicyVariant:
    try:
        return POLICY_VARIANTS[name]
    except KeyError:
        raise ValueError(f"unknown SAC variant {name!r}; known: {sorted(POLICY_VARIANTS)}") from None


def selected_checkpoint(table_path: str | os.PathLike, variant: PolicyVariant, n_joints: int) -> str:
    """The checkpoint Table 5.1 (``reports/table_5_1.csv``) selected for ``variant`` at N = ``n_joints``.

    ValueError naming the table when it has no row, or more than one, for the variant's
    (kind, loss, N, latent dim).
    """
    from ikrl.io import read_table

    if not variant.uses_latent_model:
        raise ValueError(f"SAC variant {variant.name!r} uses no latent model")
    table = read_table(table_path, ("kind", "loss", "n_joints", "latent_dim", "checkpoint"), what="Table 5.1")
    dims = table["latent_dim"]
    same_dim = dims.isna() if variant.latent_dim is None else (dims == variant.latent_dim)
    rows = table[
        (table["kind"] == variant.latent_kind) & (table["loss"] == variant.loss) & (table["n_joints"] == n_joints) & same_dim
    ]
    what = f"kind={variant.latent_kind}, loss={variant.loss}, N={n_joints}, latent_dim={variant.latent_dim}"
    if len(rows) != 1:
        found = "no row" if rows.empty else f"{len(rows)} rows"
        raise ValueError(f"{table_path} has {found} for {what} (needed by SAC variant {variant.name!r})")
    return str(rows["checkpoint"].iloc[0])
