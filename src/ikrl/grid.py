"""The experiment grid of a workflow config: which SAC runs, solver evaluations and latent-model groups it
asks for, the SAC hyperparameters of each N, and the checks of what the JSON schema cannot check.

SAC runs are trained as populations (``ikrl.sac.population``): one job per (variant, N) and group
of seeds. One enumeration for everything that needs it: the workflow's rules (``workflow/rules/common.smk``)
``tools/thesis_estimate.py`` and the figure catalogue (``ikrl.figure_catalogue``). ``config`` is a workflow config as a dict (``config/*.yaml``);
keys the schema gives defaults for may be missing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ikrl.latent.kinds import has_latent_dim
from ikrl.validation import check_seeds  # noqa: F401  (re-exported: the trainers' seeds check)

Config = Mapping[str, Any]


def n_joints_by_variant(config: Config) -> dict[str, list[int]]:
    """``sac.n_joints_by_variant`` without its null entries (an overlay's way to drop one of its base
    config's entries: --configfile merges the mappings key by key)."""
    by_variant = config["sac"].get("n_joints_by_variant") or {}
    return {variant: list(values) for variant, values in by_variant.items() if values is not None}


def sac_n_joints(config: Config, variant: str) -> list[int]:
    """The N values ``variant`` trains on: ``sac.n_joints_by_variant[variant]``, else ``sac.n_joints``."""
    return n_joints_by_variant(config).get(variant, list(config["sac"]["n_joints"]))


def sac_runs(config: Config) -> list[tuple[str, int, int]]:
    """Every (variant, N, seed) the config trains, in config order."""
    sac = config["sac"]
    return [(v, n, s) for v in sac["variants"] for n in sac_n_joints(config, v) for s in sac["seeds"]]


def sac_variant_n_joints(config: Config) -> list[int]:
    """Every N some configured SAC variant trains on, sorted."""
    return sorted({n for v in config["sac"]["variants"] for n in sac_n_joints(config, v)})


def sac_cells(config: Config) -> list[tuple[str, int]]:
    """Every (variant, N) a policy is trained and evaluated for (each over all ``sac.seeds``), in config order."""
    return [(v, n) for v in config["sac"]["variants"] for n in sac_n_joints(config, v)]


def myopic_cells(config: Config) -> list[tuple[str, int]]:
    """The (variant, N) cells that train with gamma 0, a myopic critic (the ones ``analyses/myopic_gap.py`` reads)."""
    from ikrl.variants import sac_config

    return [(v, n) for v, n in sac_cells(config) if sac_config(v, sac_hyperparameters(config, n)).gamma == 0.0]


def analysis_cells(config: Config) -> list[tuple[str, str | None, int]]:
    """Every (analysis, variant, N) the config's runs support: ``arm_extension`` for every SAC cell,
    ``myopic_gap`` for the gamma-0 ones, and at each N of those the task's (variant None): ``myopic_optimum``, and
    ``perfect_critic`` where the config trains on Alg. 1's schedule (``perfect_critic_settings``); none where the far-target diagnoses do not apply (an arm of other than
    unit segments, which they do not model, or a grid without an outer ring)."""
    from ikrl.env import EnvRules

    # a config file as written may leave both to the schema's defaults (unit segments, the 17 x 17 grid)
    segment_length = (config.get("env") or {}).get("segment_length", EnvRules.segment_length)
    grid_size = (config.get("evaluation") or {}).get("grid_size")
    if float(segment_length) != 1.0 or (grid_size is not None and int(grid_size) < 2):
        return []
    myopic_ns = sorted({n for _, n in myopic_cells(config)})
    cells: list[tuple[str, str | None, int]] = [("arm_extension", v, n) for v, n in sac_cells(config)]
    cells += [("myopic_gap", v, n) for v, n in myopic_cells(config)]
    cells += [("myopic_optimum", None, n) for n in myopic_ns]
    return cells + [("perfect_critic", None, n) for n in myopic_ns if perfect_critic_settings(config, n) is not None]


def perfect_critic_settings(config: Config, n_joints: int) -> dict[str, Any] | None:
    """What ``analyses/perfect_critic.py`` trains the config's actor with at N: the plain actor's widths and
    learning rate, the batch and the updates of the config's SAC settings there (``sac.hyperparameters`` with its
    ``by_n_joints``), its seeds; None on the step schedule, whose number of updates the episodes' lengths decide."""
    from ikrl.variants import sac_config

    sac = sac_config("baseline", sac_hyperparameters(config, n_joints))
    if sac.schedule != "episode":
        return None
    return {"updates": sac.n_episodes * sac.train_iterations, "batch_size": sac.batch_size, "lr": sac.lr_actor,
            "actor_hidden": list(sac.actor_hidden), "seeds": list(config["sac"]["seeds"])}  # fmt: skip


def variants_at(config: Config, n_joints: int, variants: Sequence[str] | None = None) -> list[str]:
    """The configured SAC variants (of ``variants``, in their order; None: all) that train at N = n_joints."""
    configured = list(config["sac"]["variants"])
    chosen = configured if variants is None else [v for v in variants if v in configured]
    return [v for v in chosen if int(n_joints) in sac_n_joints(config, v)]


def sac_hyperparameters(config: Config, n_joints: int) -> dict[str, Any]:
    """The SACConfig fields of one N: ``sac.hyperparameters``, with ``sac.by_n_joints[N]`` over them."""
    sac = config["sac"]
    by_n = {_n_key(n): overrides for n, overrides in (sac.get("by_n_joints") or {}).items()}
    return {**sac["hyperparameters"], **by_n.get(int(n_joints), {})}


def _n_key(key: Any) -> int:
    """A ``sac.by_n_joints`` key as its N: YAML reads ``10:`` as an int, JSON and quoted keys are strings of
    digits. ValueError naming the key for anything else (``two``, ``2.5``, ``true``)."""
    if isinstance(key, str) and key.strip().isdigit():
        key = int(key)
    if isinstance(key, bool) or not isinstance(key, (int, np.integer)) or key < 1:
        raise ValueError(f"config key sac.by_n_joints.{key}: {key!r} is not an N (a joint count, an integer >= 1)")
    return int(key)


def learning_curve(config: Config) -> dict[str, int] | None:
    """The ``ikrl.sac.learning_curve.LearningCurve`` fields of the config's SAC runs (``sac.learning_curve``;
    the grid size defaults to the evaluation's, the episodes are the evaluation's), or None where it is off."""
    curve = config["sac"].get("learning_curve")
    if not curve:
        return None
    grid_size = curve.get("grid_size") or config["evaluation"]["grid_size"]
    return {
        "every": int(curve["every"]),
        "grid_size": int(grid_size),
        "n_time_steps": int(config["env"]["n_time_steps"]),
    }


def solver_runs(config: Config) -> list[tuple[str, int, int]]:
    """Every (solver, N, seed) evaluated: classical solvers are deterministic, so one run (seed 0) per (solver, N)."""
    solvers = config["solvers"]
    return [(solver, n, 0) for solver in solvers["variants"] for n in solvers["n_joints"]]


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
        dims = experiment.get("latent_dims", [0]) if has_latent_dim(experiment["kind"]) else [0]
        groups += [(experiment["kind"], experiment["loss"], n, d) for n in experiment["n_joints"] for d in dims]
    return groups


def latent_kinds_and_losses(config: Config) -> list[tuple[str, str]]:
    """Every (kind, loss) of the latent experiments, sorted: one validation figure each."""
    return sorted({(kind, loss) for kind, loss, _, _ in latent_groups(config)})


def check_config(config: Config, *, reused_models: bool = True) -> None:
    """Refuse, before any job, what the JSON schema cannot check: a VAE experiment without latent sizes
    (:func:`check_experiments`), keys that select nothing (:func:`check_selections`), SAC hyperparameters
    that are no ``SACConfig`` fields at some N (with each variant's own overrides, ``ikrl.variants``), a
    latent variant whose latent model no experiment trains (or, with ``latent.selection_from``, whose reused
    model is not there: unless ``reused_models`` is False, for reading a run whose latent rows wait for
    another config's Table 5.1), latent hyperparameters that are no ``LatentConfig`` fields, and a dataset
    truncation that keeps almost no draws. ValueError naming the config key."""
    check_experiments(config)
    check_selections(config)
    _check_sac(config, reused_models=reused_models)
    _check_latent(config)
    _check_datasets(config)


def _check_datasets(config: Config) -> None:
    from ikrl.data import check_truncation

    datasets = config.get("datasets", {})
    try:  # a truncation far below std: the make_dataset jobs would redraw for ever
        check_truncation(datasets.get("std", 0.2), datasets.get("truncation", 0.0))
    except ValueError as error:
        raise ValueError(f"config key datasets.truncation: {error}") from None


def _check_sac(config: Config, *, reused_models: bool = True) -> None:
    from ikrl.sac.config import SACConfig
    from ikrl.variants import POLICY_VARIANTS, sac_config

    sac = config["sac"]
    for n in sorted(set(sac_variant_n_joints(config)) | set(sac["n_joints"])):
        try:
            SACConfig.from_dict(sac_hyperparameters(config, n))
            for variant in sac["variants"]:
                if n in sac_n_joints(config, variant):
                    sac_config(variant, sac_hyperparameters(config, n))
        except ValueError as error:
            raise ValueError(f"config key sac.hyperparameters (N = {n}): {error}") from None
    if unused := sorted(set(n_joints_by_variant(config)) - set(sac["variants"])):
        raise ValueError(f"config key sac.n_joints_by_variant names variants not in sac.variants: {unused}")
    if selection_sources(config):
        _check_reused_selection(config, models=reused_models)
        return
    # A latent variant needs its latent-model group trained at each of its N (Table 5.1 row).
    groups = set(latent_groups(config))
    for variant in sac["variants"]:
        v = POLICY_VARIANTS[variant]
        for n in sac_n_joints(config, variant) if v.uses_latent_model else []:
            if (v.latent_kind, v.loss, n, v.latent_dim or 0) not in groups:
                raise ValueError(
                    f"config key sac.variants: {variant} at N = {n} acts through the {v.latent_kind} model "
                    f"(loss {v.loss}, latent dim {v.latent_dim}), but latent.experiments trains no such model"
                )


def selection_sources(config: Config) -> list[str]:
    """The configs named by ``latent.selection_from`` (one name or a list), in order; empty without the key."""
    source = config["latent"].get("selection_from")
    return [] if source is None else [source] if isinstance(source, str) else list(source)


def selection_tables(config: Config) -> list[str]:
    """The Table 5.1 of each config ``latent.selection_from`` names, in order (relative to the project root)."""
    from ikrl.paths import ReportFiles

    return [ReportFiles(source).table_5_1 for source in selection_sources(config)]


def latent_selection_table(config: Config, variant: str, n_joints: int) -> str:
    """The Table 5.1 whose selected checkpoint ``variant`` freezes at N = ``n_joints``: this config's own, or,
    with ``latent.selection_from``, the first listed config's table that has a row for it (the first listed
    table where none has: the check then names it)."""
    from pathlib import Path

    from ikrl.paths import ReportFiles
    from ikrl.variants import POLICY_VARIANTS, has_selection

    tables = selection_tables(config)
    if not tables:
        return ReportFiles(config["name"]).table_5_1
    for table in tables:
        if Path(table).is_file() and has_selection(table, POLICY_VARIANTS[variant], n_joints):
            return table
    return tables[0]


def _check_reused_selection(config: Config, *, models: bool = True) -> None:
    """``latent.selection_from``: it names other configs, once each; and (``models``) each named config's Table
    5.1 exists, one of them has a row for every latent variant at each of its N, and each selected checkpoint
    exists and is that model for this arm (kind, N, latent dim, segment length: what train-sac checks, here before
    any job). Relative to the project root, where the workflow runs. ValueError naming the key."""
    from pathlib import Path

    from ikrl.sac.latent_actors import frozen_model_actor_factory
    from ikrl.variants import POLICY_VARIANTS, selected_checkpoint

    sources = selection_sources(config)
    key = f"config key latent.selection_from: {config['latent']['selection_from']!r}"
    if config["name"] in sources:
        raise ValueError(f"{key} names this config's own name; drop it to use this config's Table 5.1")
    if len(set(sources)) < len(sources):
        raise ValueError(f"{key} names a config twice")
    if config["latent"]["experiments"]:
        raise ValueError(
            f"{key} reuses those configs' latent models, so this config trains none: empty latent.experiments"
        )
    if not models:
        return
    needed = [(POLICY_VARIANTS[variant], n) for variant in config["sac"]["variants"]
              for n in sac_n_joints(config, variant) if POLICY_VARIANTS[variant].uses_latent_model]  # fmt: skip
    missing = [table for table in selection_tables(config) if not Path(table).is_file()]
    if needed and missing:
        raise ValueError(f"{key}: its Table 5.1 {missing[0]} does not exist (build it with that config first)")
    segment_length = config["env"]["segment_length"]
    for variant, n in needed:
        try:
            checkpoint = selected_checkpoint(latent_selection_table(config, variant.name, n), variant, n)
            assert variant.latent_kind is not None  # a variant that uses a latent model names its kind
            frozen_model_actor_factory(checkpoint, kind=variant.latent_kind, n_joints=n, latent_dim=variant.latent_dim,
                                       position_scale=segment_length * n, segment_length=segment_length)  # fmt: skip
        except (ValueError, OSError) as error:
            raise ValueError(f"{key}: {variant.name} at N = {n}: {error}") from None


def _check_latent(config: Config) -> None:
    from ikrl.latent import LatentConfig

    for kind, loss, n, d in latent_groups(config):
        try:
            LatentConfig.thesis(kind, n, latent_dim=d or None, loss=loss, **config["latent"]["hyperparameters"][kind])
        except (TypeError, ValueError) as error:
            raise ValueError(f"config key latent.hyperparameters.{kind} ({kind}, {loss}, N = {n}): {error}") from None


def check_experiments(config: Config) -> None:
    """Refuse a ``kind: vae`` entry of ``latent.experiments`` without ``latent_dims``, naming the entry:
    a VAE needs its latent sizes (a supervised model has none)."""
    for i, experiment in enumerate((config.get("latent") or {}).get("experiments") or []):
        if has_latent_dim(experiment.get("kind")) and "latent_dims" not in experiment:
            raise ValueError(
                f"config key latent.experiments[{i}].latent_dims is missing: the {experiment['kind']} experiment "
                f"(loss {experiment.get('loss')}, n_joints {experiment.get('n_joints')}) needs its latent sizes, "
                "e.g. latent_dims: [2, 4, 8]"
            )


def check_selections(config: Config) -> None:
    """Refuse config keys that select nothing, naming the key: a variant whose N list is empty, a
    ``sac.by_n_joints`` override for an N no variant trains, solvers with no N to run at, and
    (typos waiting to happen) ``latent.hyperparameters`` of a kind no experiment uses that are
    not valid ``LatentConfig`` fields."""
    sac = config.get("sac", {})
    for variant in sac.get("variants", []):
        if not sac_n_joints(config, variant):
            raise ValueError(
                f"config key sac.n_joints is empty (and sac.n_joints_by_variant gives {variant} none): "
                f"SAC variant {variant} would train at no N"
            )
    trained = sorted({n for variant in sac.get("variants", []) for n in sac_n_joints(config, variant)})
    unused = sorted(n for n in map(_n_key, sac.get("by_n_joints") or {}) if n not in trained)
    if unused:
        raise ValueError(
            f"config key sac.by_n_joints overrides N = {unused}, which no variant in sac.variants trains "
            f"(they train N = {trained})"
        )
    solvers = config.get("solvers", {})
    if solvers.get("variants") and not solvers.get("n_joints"):
        raise ValueError(f"config key solvers.n_joints is empty: solvers {solvers['variants']} would run at no N")
    latent = config.get("latent", {})
    used = {kind for kind, _, _, _ in latent_groups(config)}
    for kind, hyperparameters in (latent.get("hyperparameters") or {}).items():
        if kind in used or not hyperparameters:
            continue  # the workflow checks the used ones at each of their N
        from ikrl.latent import LatentConfig

        try:
            LatentConfig.thesis(kind, 2, latent_dim=2 if has_latent_dim(kind) else None, loss="distance",
                                **hyperparameters)  # fmt: skip
        except (TypeError, ValueError) as error:
            raise ValueError(f"config key latent.hyperparameters.{kind} (no experiment uses it yet): {error}") from None
