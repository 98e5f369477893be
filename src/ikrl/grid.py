"""The experiment grid of a workflow config: which SAC runs and which latent-model groups it trains.

SAC runs are trained as populations (``ikrl.sac.population``): one job per (variant, N) and group
of seeds. One enumeration for everything that needs it: the workflow's rules (``workflow/rules/common.smk``)
and ``benchmarks/thesis_estimate.py``. ``config`` is a workflow config as a dict (``config/*.yaml``);
keys the schema gives defaults for may be missing.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

Config = Mapping[str, Any]


def sac_n_joints(config: Config, variant: str) -> list[int]:
    """The N values ``variant`` trains on: ``sac.n_joints_by_variant[variant]``, else ``sac.n_joints``."""
    sac = config["sac"]
    return list((sac.get("n_joints_by_variant") or {}).get(variant, sac["n_joints"]))


def sac_runs(config: Config) -> list[tuple[str, int, int]]:
    """Every (variant, N, seed) the config trains, in config order."""
    sac = config["sac"]
    return [(v, n, s) for v in sac["variants"] for n in sac_n_joints(config, v) for s in sac["seeds"]]


def check_seeds(seeds: Sequence[int]) -> list[int]:
    """The population's seeds as ints; ValueError for none, a non-integer or a duplicate."""
    seeds = list(seeds)
    if not seeds:
        raise ValueError("a population needs at least one seed")
    out = []
    for seed in seeds:
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seeds must be ints >= 0, got {seed!r}")
        out.append(int(seed))
    duplicates = sorted({s for s in out if out.count(s) > 1})
    if duplicates:
        raise ValueError(f"a population's seeds must differ; repeated: {duplicates}")
    return out


def sac_seed_groups(config: Config) -> list[list[int]]:
    """The config's SAC seeds split into the populations of one job each: ``sac.seeds_per_job``
    seeds at a time, in config order (null or missing: all seeds in one job)."""
    sac = config["sac"]
    seeds = list(sac["seeds"])
    size = sac.get("seeds_per_job") or len(seeds)
    return [seeds[i : i + size] for i in range(0, len(seeds), size)]


def sac_jobs(config: Config) -> list[tuple[str, int, tuple[int, ...]]]:
    """Every (variant, N, seeds) population the config trains: one train_sac job each."""
    sac = config["sac"]
    groups = sac_seed_groups(config)
    return [(v, n, tuple(g)) for v in sac["variants"] for n in sac_n_joints(config, v) for g in groups]


def seeds_tag(seeds) -> str:
    """The seeds of a population as one path / name component: [0, 1, 2] -> "0-1-2"."""
    return "-".join(str(int(s)) for s in seeds)


def latent_groups(config: Config) -> list[tuple[str, str, int, int]]:
    """Every (kind, loss, N, latent dim) of ``latent.experiments`` (latent dim 0: a supervised model).

    Each group is trained once per ``latent.seeds`` seed, and Table 5.1 selects one checkpoint per group.
    """
    groups = []
    for experiment in config["latent"]["experiments"]:
        dims = experiment.get("latent_dims", [0]) if experiment["kind"] == "vae" else [0]
        groups += [(experiment["kind"], experiment["loss"], n, d) for n in experiment["n_joints"] for d in dims]
    return groups
