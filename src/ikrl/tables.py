"""The thesis's tables, rebuilt from per-run results, with the published values beside ours."""

from __future__ import annotations

import os
from collections.abc import Iterable

import numpy as np
import pandas as pd

from ikrl.evaluate import NO_CHECKPOINT, ORIGIN, RUN_KEYS, read_evaluation_file
from ikrl.solvers import SOLVERS
from ikrl.stats import summarize
from ikrl.variants import POLICY_VARIANTS

# Row names of the tables, from the two registries (rules, results, tables and MLflow tags use them).
SOLVER_VARIANTS = tuple(SOLVERS)
VARIANTS = (*POLICY_VARIANTS, *SOLVER_VARIANTS)

# Table 6.1 of the thesis (docs/thesis.md §7): (solved ratio, mean closest distance) per (variant, N),
# one seed per cell. The thesis has no classical-solver rows.
THESIS_TABLE_6_1: dict[tuple[str, int], tuple[float, float]] = {
    ("baseline", 2): (0.73, 0.09), ("baseline", 5): (0.83, 0.10), ("baseline", 10): (0.57, 0.32),
    ("baseline", 15): (0.42, 0.74), ("baseline", 20): (0.30, 0.82),
    ("latent_2", 2): (0.66, 0.11), ("latent_2", 5): (0.78, 0.15), ("latent_2", 10): (0.33, 0.83),
    ("latent_2", 15): (0.04, 3.62),
    ("latent_4", 2): (0.76, 0.09), ("latent_4", 5): (0.84, 0.09), ("latent_4", 10): (0.54, 0.50),
    ("latent_4", 15): (0.04, 3.89),
    ("latent_8", 2): (0.72, 0.09), ("latent_8", 5): (0.88, 0.08), ("latent_8", 10): (0.22, 2.97),
    ("latent_8", 15): (0.06, 4.22),
    ("latent_imitation_4", 2): (0.85, 0.08), ("latent_imitation_4", 5): (0.85, 0.10),
    ("latent_imitation_4", 10): (0.45, 0.44), ("latent_imitation_4", 15): (0.11, 2.01),
    ("super_distance", 2): (0.62, 0.11), ("super_distance", 5): (0.60, 0.20), ("super_distance", 10): (0.53, 0.64),
    ("super_imitation", 2): (0.19, 0.37), ("super_imitation", 5): (0.25, 0.34), ("super_imitation", 10): (0.21, 0.71),
}  # fmt: skip

# Table 5.2 of the thesis: policy log-probability over the last 50 episodes, (mean, std) over 10 seeds.
THESIS_TABLE_5_2: dict[tuple[str, int], tuple[float, float]] = {
    ("baseline", 2): (-5.2, 1.0), ("baseline", 5): (-15.2, 1.6), ("baseline", 10): (-32.5, 2.6),
    ("baseline", 15): (-47.8, 3.6),
    ("latent_4", 2): (-13.5, 2.9), ("latent_4", 5): (-15.6, 2.5), ("latent_4", 10): (-15.5, 4.4),
    ("latent_4", 15): (32.8, 102.4),
    ("latent_imitation_4", 2): (-12.6, 4.0), ("latent_imitation_4", 5): (-12.4, 1.5),
    ("latent_imitation_4", 10): (-13.2, 0.8), ("latent_imitation_4", 15): (-23.2, 3.3),
    ("super_distance", 2): (-9.0, 1.0), ("super_distance", 5): (-10.5, 0.4), ("super_distance", 10): (-10.9, 1.0),
    ("super_imitation", 2): (11.0, 2.1), ("super_imitation", 5): (41.8, 2.8), ("super_imitation", 10): (39.7, 2.9),
}  # fmt: skip

TABLE_5_2_COLUMNS = (
    "variant", "n_joints", "n_seeds", "log_prob_mean", "log_prob_std", "log_prob_ci_low", "log_prob_ci_high",
    "thesis_log_prob_mean", "thesis_log_prob_std", "config",
)  # fmt: skip

TABLE_6_1_COLUMNS = (
    "variant",
    "n_joints",
    "n_seeds",
    "solved_ratio_mean",
    "solved_ratio_std",
    "solved_ratio_ci_low",
    "solved_ratio_ci_high",
    "solved_ratio_min",
    "solved_ratio_max",
    "min_distance_mean",
    "min_distance_std",
    "min_distance_ci_low",
    "min_distance_ci_high",
    "thesis_solved_ratio",
    "thesis_min_distance",
    "thesis_within_seed_range",
    "config",
)


def read_evaluations(paths: Iterable[str | os.PathLike]) -> pd.DataFrame:
    """Per-run summaries (one row per evaluation file) from per-target evaluation tables.

    Each file carries its variant, n_joints and seed as columns, so the table is built
    from what the files say they are, not from their names; files made on different grids or
    tasks (grid shape, segment length, epsilon, episode length) or for different configs are refused, and so are
    files of one row (variant, N) whose checkpoints' training budgets differ, and two files of one checkpoint;
    each naming two of the files and the values.
    """
    rows = []
    first: tuple[str, dict] | None = None
    for path in paths:
        frame = read_evaluation_file(path)
        task = _task(frame)
        if first is None:
            first = (str(path), task)
        elif task != first[1]:
            differs = {k: (first[1][k], task[k]) for k in task if task[k] != first[1][k]}
            raise ValueError(
                f"evaluation files {first[0]} and {path} were made on different tasks or grids "
                f"({', '.join(f'{k}: {a} vs {b}' for k, (a, b) in differs.items())}); one table compares like with like"
            )
        rows.append(
            {
                **frame[[*RUN_KEYS, *ORIGIN]].iloc[0].to_dict(),
                "solved_ratio": frame["solved"].astype(bool).mean(),
                "min_distance": frame["min_distance"].mean(),
                "path": str(path),
            }
        )
    runs = pd.DataFrame(rows, columns=[*RUN_KEYS, *ORIGIN, "solved_ratio", "min_distance", "path"])
    duplicated = runs.duplicated(list(RUN_KEYS), keep=False)
    if duplicated.any():
        raise ValueError(f"several evaluation files for the same run: {runs.loc[duplicated, 'path'].tolist()}")
    _check_origins(runs)
    return runs


def _check_origins(runs: pd.DataFrame) -> None:
    """One table, one config; one row (variant, N), one training budget; one checkpoint, one file."""

    def refuse(a: pd.Series, b: pd.Series, what: str, column: str) -> None:
        raise ValueError(
            f"evaluation files {a['path']} and {b['path']} {what} ({column}: {a[column]!r} vs {b[column]!r}); "
            "a row of Table 6.1 averages the seeds of one config and one training budget"
        )

    if len(configs := runs.drop_duplicates("config_name")) > 1:
        refuse(configs.iloc[0], configs.iloc[1], "were made for different configs", "config_name")
    for (variant, n_joints), group in runs.groupby(["variant", "n_joints"], sort=False):
        if len(budgets := group.drop_duplicates("training_budget")) > 1:
            refuse(budgets.iloc[0], budgets.iloc[1], f"of {variant} N = {n_joints} were trained to different "
                   "budgets", "training_budget")  # fmt: skip
    policies = runs[runs["checkpoint_sha256"] != NO_CHECKPOINT]
    same = policies[policies.duplicated("checkpoint_sha256", keep=False)]
    if not same.empty:
        a, b = (
            row for _, row in same[same["checkpoint_sha256"] == same["checkpoint_sha256"].iloc[0]].head(2).iterrows()
        )
        raise ValueError(
            f"evaluation files {a['path']} and {b['path']} evaluate the same checkpoint (checkpoint_sha256 "
            f"{a['checkpoint_sha256']}) as {a['variant']} N = {a['n_joints']} seed {a['seed']} and {b['variant']} "
            f"N = {b['n_joints']} seed {b['seed']}: one policy would count as two runs"
        )


def _task(frame: pd.DataFrame) -> dict:
    """What every evaluation of one table must share: the grid's shape, the arm's segments, the task."""
    return {
        "grid": f"{int(frame['radius_index'].max()) + 1} x {int(frame['angle_index'].max()) + 1}",
        "segment_length": float(frame["segment_length"].iloc[0]),
        "epsilon": float(frame["epsilon"].iloc[0]),
        "n_time_steps": int(frame["n_time_steps"].iloc[0]),
    }


def table_6_1(
    runs: pd.DataFrame,
    config_name: str,
    confidence: float = 0.95,
    n_resamples: int = 10_000,
    seed: int = 0,
) -> pd.DataFrame:
    """Table 6.1: solved ratio and mean closest distance per (variant, N), over seeds.

    Beside the mean, std and CI, the lowest and highest solved ratio of any seed, and whether the
    thesis's single-seed solved ratio lies within that range (empty where the thesis has no value).
    """
    unknown = set(runs["variant"]) - set(VARIANTS)
    if unknown:
        raise ValueError(f"unknown variants {sorted(unknown)}; known: {VARIANTS}")
    rows = []
    for (variant, n_joints), group in runs.groupby(["variant", "n_joints"], sort=False):
        solved = _summary(
            group["solved_ratio"], f"{variant} N = {n_joints}, solved_ratio", confidence, n_resamples, seed
        )
        distance = _summary(
            group["min_distance"], f"{variant} N = {n_joints}, min_distance", confidence, n_resamples, seed
        )
        thesis = THESIS_TABLE_6_1.get((variant, int(n_joints)), (np.nan, np.nan))
        rows.append(
            {
                "variant": variant,
                "n_joints": int(n_joints),
                "n_seeds": solved.n,
                "solved_ratio_mean": solved.mean,
                "solved_ratio_std": solved.std,
                "solved_ratio_ci_low": solved.ci_low,
                "solved_ratio_ci_high": solved.ci_high,
                "solved_ratio_min": float(group["solved_ratio"].min()),
                "solved_ratio_max": float(group["solved_ratio"].max()),
                "min_distance_mean": distance.mean,
                "min_distance_std": distance.std,
                "min_distance_ci_low": distance.ci_low,
                "min_distance_ci_high": distance.ci_high,
                "thesis_solved_ratio": thesis[0],
                "thesis_min_distance": thesis[1],
                "thesis_within_seed_range": (
                    None
                    if np.isnan(thesis[0])
                    else bool(group["solved_ratio"].min() <= thesis[0] <= group["solved_ratio"].max())
                ),
                "config": config_name,
            }
        )
    return _in_variant_order(pd.DataFrame(rows, columns=list(TABLE_6_1_COLUMNS)))


def table_5_2(
    histories: pd.DataFrame,
    config_name: str,
    last_episodes: int = 50,
    confidence: float = 0.95,
    n_resamples: int = 10_000,
    seed: int = 0,
) -> pd.DataFrame:
    """Table 5.2: the policy's log-probability over the last ``last_episodes`` episodes.

    ``histories`` has one row per (variant, n_joints, seed, episode) with a ``log_prob``
    column (the mean log-probability of the actions sampled in that episode). Per run we
    average the last episodes, then summarise over seeds.
    """
    required = {"variant", "n_joints", "seed", "episode", "log_prob"}
    if missing := required - set(histories.columns):
        raise ValueError(f"training histories lack columns {sorted(missing)}")
    rows = []
    for (variant, n_joints), group in histories.groupby(["variant", "n_joints"], sort=False):
        per_seed = [
            run.sort_values("episode")["log_prob"].tail(last_episodes).mean() for _, run in group.groupby("seed")
        ]
        summary = _summary(per_seed, f"{variant} N = {n_joints}, log_prob", confidence, n_resamples, seed)
        thesis = THESIS_TABLE_5_2.get((variant, int(n_joints)), (np.nan, np.nan))
        rows.append(
            {
                "variant": variant,
                "n_joints": int(n_joints),
                "n_seeds": summary.n,
                "log_prob_mean": summary.mean,
                "log_prob_std": summary.std,
                "log_prob_ci_low": summary.ci_low,
                "log_prob_ci_high": summary.ci_high,
                "thesis_log_prob_mean": thesis[0],
                "thesis_log_prob_std": thesis[1],
                "config": config_name,
            }
        )
    return _in_variant_order(pd.DataFrame(rows, columns=list(TABLE_5_2_COLUMNS)))


def _summary(values, cell: str, confidence: float, n_resamples: int, seed: int):
    """``ikrl.stats.summarize`` of one cell's per-seed values; its refusal (an interval that excludes the mean)
    names the cell."""
    try:
        return summarize(values, confidence, n_resamples, seed)
    except ValueError as error:
        raise ValueError(f"{cell}: {error}") from error


def table_5_1(selection: pd.DataFrame, config_name: str) -> pd.DataFrame:
    """Table 5.1: the best checkpoint per (kind, loss, N, latent dim) across seeds (``ikrl.latent.select_best``),
    in that order, latent dim empty for a supervised model (not 2.0 for a VAE), and the config's name."""
    table = selection.sort_values(["kind", "loss", "n_joints", "latent_dim"])
    table["latent_dim"] = table["latent_dim"].astype("Int64")
    table["config"] = config_name
    return table


def _in_variant_order(table: pd.DataFrame) -> pd.DataFrame:
    order = {variant: index for index, variant in enumerate(VARIANTS)}
    table = table.sort_values(["variant", "n_joints"], key=lambda c: c.map(order) if c.name == "variant" else c)
    return table.reset_index(drop=True)


def format_number(value: float, digits: int = 2) -> str:
    """A table cell for Markdown: the value to ``digits`` decimals, a dash where there is none."""
    return "–" if pd.isna(value) else f"{value:.{digits}f}"


def table_6_1_markdown(table: pd.DataFrame) -> str:
    """Table 6.1 as a Markdown table for a README: a row per (variant, N), the solved ratio's mean ± std
    [95 % CI] and seed range, the mean closest distance, the thesis's values and whether its solved ratio
    lies within the seeds' range."""

    number = format_number

    lines = [
        "| variant | N | seeds | solved ratio mean ± std [CI] | seed range | closest distance | thesis | thesis within range |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in table.itertuples():
        std = "" if pd.isna(row.solved_ratio_std) else f" ± {row.solved_ratio_std:.2f}"
        inside = row.thesis_within_seed_range
        within = "–" if inside is None or pd.isna(inside) else ("yes" if bool(inside) else "no")
        thesis = (
            "–"
            if pd.isna(row.thesis_solved_ratio)
            else f"{row.thesis_solved_ratio:.2f} / {row.thesis_min_distance:.2f}"
        )
        lines.append(
            f"| {row.variant} | {row.n_joints} | {row.n_seeds} | {row.solved_ratio_mean:.2f}{std} "
            f"[{number(row.solved_ratio_ci_low)}, {number(row.solved_ratio_ci_high)}] | "
            f"{number(row.solved_ratio_min)}-{number(row.solved_ratio_max)} | {number(row.min_distance_mean)} | "
            f"{thesis} | {within} |"
        )
    return "\n".join(lines) + "\n"
