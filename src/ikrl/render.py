"""Tables in the docs rendered from the results archive, between markers, so no number is typed by hand.

A page marks each generated block with what to render and from which files (paths from the project root)::

    <!-- render: table-6-1 docs/results/default -->
    ...generated, replaced on every render...
    <!-- end render -->

``ikrl render-docs PAGE...`` rewrites the blocks; ``--check`` changes nothing and fails, naming the page and the
block, where a page differs from what its data renders to (a test runs it over every tracked page). The kinds of
block are ``RENDERERS``'s keys; each takes one or more archive folders (``ikrl.archive``).
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable, Sequence
from pathlib import Path

import pandas as pd

from ikrl.archive import JOB_TIMES, RUN_INFO, STATUS
from ikrl.tables import format_number as _number

BLOCK = re.compile(r"(<!-- render: (?P<spec>[^>]*?) -->\n)(?P<body>.*?)(<!-- end render -->)", re.S)


def _read(folder: Path, name: str) -> pd.DataFrame:
    """An archive's table, complete and with rows (``ikrl.io.read_table``): a file cut short is named, not
    rendered into the docs as shorter numbers."""
    from ikrl.io import read_table

    path = folder / name
    if not path.is_file():
        raise ValueError(f"no {path}")
    return read_table(path, what="results archive table")


def table_6_1(folder: Path) -> str:
    """Table 6.1 of an archive beside the thesis's values (``ikrl.tables.table_6_1_markdown``)."""
    from ikrl.tables import table_6_1_markdown

    return table_6_1_markdown(_read(folder, "table_6_1.csv"))


def _latent_dim(value) -> str:
    """A latent group's latent dimension as Table 5.1 shows it: ``–`` for a model without one (supervised)."""
    return "–" if pd.isna(value) else str(int(value))


def table_5_1(folder: Path) -> str:
    """Table 5.1: the selected latent model per group, its seed, epoch and losses."""
    table = _read(folder, "table_5_1.csv")
    lines = ["| kind | loss | N | latent dim | selected seed | epoch | validation loss | test loss |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for row in table.itertuples():
        lines.append(f"| {row.kind} | {row.loss} | {row.n_joints} | {_latent_dim(row.latent_dim)} | {row.seed} | {row.epoch} | "
                     f"{_number(row.val_loss, 4)} | {_number(row.test_loss, 4)} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def table_5_2(folder: Path) -> str:
    """Table 5.2: the policy's log-probability at the end of training, beside the thesis's."""
    table = _read(folder, "table_5_2.csv")
    lines = ["| variant | N | seeds | log-prob mean ± std [CI] | thesis |", "|---|---|---|---|---|"]
    for row in table.itertuples():
        std = "" if pd.isna(row.log_prob_std) else f" ± {row.log_prob_std:.1f}"
        thesis = "–" if pd.isna(row.thesis_log_prob_mean) else f"{row.thesis_log_prob_mean:.1f} ± {row.thesis_log_prob_std:.1f}"  # fmt: skip
        lines.append(f"| {row.variant} | {row.n_joints} | {row.n_seeds} | {row.log_prob_mean:.1f}{std} "
                     f"[{_number(row.log_prob_ci_low, 1)}, {_number(row.log_prob_ci_high, 1)}] | {thesis} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def latent_runs(folder: Path) -> str:
    """Every seed's latent model per group (``latent_runs.csv``): the validation loss of the one Table 5.1 selects,
    the seeds' median and worst, and the epochs at which the seeds reached their best (a best epoch among the first
    few dozen is a model that stopped improving there)."""
    table = _read(folder, "latent_runs.csv")
    lines = ["| kind | loss | N | latent dim | seeds | validation loss: selected / median / worst | best epoch (seeds' range) |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for (kind, loss, n_joints, dim), runs in table.groupby(["kind", "loss", "n_joints", "latent_dim"], sort=False,
                                                            dropna=False):  # fmt: skip
        selected = runs.loc[runs["selected"].astype(bool), "val_loss"].iloc[0]
        losses = " / ".join(
            _number(value, 4) for value in (selected, runs["val_loss"].median(), runs["val_loss"].max())
        )
        epochs = f"{int(runs['epoch'].min()):,}-{int(runs['epoch'].max()):,}"
        lines.append(f"| {kind} | {loss} | {n_joints} | {_latent_dim(dim)} | {len(runs)} | {losses} | {epochs} |")
    return "\n".join(lines) + "\n"


def _cpu_kind(info: dict) -> str:
    """ ", family 26, model 2; avx2 avx512f avx512_bf16" where run.json has them (archives from ikrl.archive.machine;
    older ones name the model only)."""
    if not info.get("cpu_family"):
        return ""
    return f", family {info['cpu_family']}, model {info['cpu_model_number']}; {' '.join(info['cpu_isa']) or 'no AVX2'}"


def cost(folder: Path) -> str:
    """Where the run ran and what it cost: CPU model, cores, torch, commit, job and CPU hours per rule."""
    info = json.loads((folder / RUN_INFO).read_text())
    times = _read(folder, JOB_TIMES)
    dispatch = " ".join(f"{k}={v}" for k, v in info.get("kernel_dispatch", {}).items()) or "the default"
    lines = [
        f"Ran on {info['cpu_model']}{_cpu_kind(info)} ({info['cpus']} CPUs), torch {info['torch']}, kernel dispatch {dispatch}, "
        f"commit `{info['commit'][:12]}`.",
        "",
        "| rule | jobs | wall s (sum) | longest job s | CPU s | peak memory MB |",
        "|---|---|---|---|---|---|",
    ]
    for row in times.itertuples():
        lines.append(f"| {row.rule} | {row.jobs} | {row.wall_seconds:,.0f} | {row.max_wall_seconds:,.0f} | "
                     f"{row.cpu_seconds:,.0f} | {_number(row.max_rss_mb, 0)} |")  # fmt: skip
    lines.append(f"| **all** | {times['jobs'].sum()} | {times['wall_seconds'].sum():,.0f} | | "
                 f"{times['cpu_seconds'].sum():,.0f} | |")  # fmt: skip
    lines.append("")
    lines.append(f"{times['cpu_seconds'].sum() / 3600:.2f} CPU-hours in all. A job's wall time includes waiting for a "
                 f"core; its CPU time does not. {_attempts_note(times)}")  # fmt: skip
    return "\n".join(lines) + "\n"


def _attempts_note(times: pd.DataFrame) -> str:
    """What the times count of a job resumed after an interruption (archives before ikrl.attempts: its last attempt)."""
    if "resumed_jobs" not in times:
        return ("Both are its last attempt's (Snakemake's `benchmark:` file): a job resumed after an interruption "
                "leaves out the attempts before.")  # fmt: skip
    resumed, unrecorded = int(times["resumed_jobs"].sum()), int(times["unrecorded_jobs"].sum())
    note = (f"Both count every attempt of a job resumed after an interruption ({resumed} of {times['jobs'].sum()} "
            "jobs), its redone episodes included")  # fmt: skip
    if unrecorded:
        return (f"{note}; {unrecorded} of them resumed from attempts that kept no ledger, so their times are lower "
                "bounds.")  # fmt: skip
    return note + "."


def compare_6_1(first: Path, second: Path) -> str:
    """Two archives' Table 6.1 cell by cell: each mean ± std and seed range, the difference of the means, and
    whether each mean lies within the other's seed range (the spread a rerun can be expected to fall in)."""
    a, b = _read(first, "table_6_1.csv"), _read(second, "table_6_1.csv")
    merged = a.merge(b, on=["variant", "n_joints"], suffixes=("_a", "_b"), validate="one_to_one")
    lines = [
        f"| variant | N | {first.name} | {second.name} | difference | within each other's seed range |",
        "|---|---|---|---|---|---|",
    ]

    def cell(row, side: str) -> str:
        std = getattr(row, f"solved_ratio_std_{side}")
        return (f"{getattr(row, f'solved_ratio_mean_{side}'):.2f}{'' if pd.isna(std) else f' ± {std:.2f}'} "
                f"({getattr(row, f'solved_ratio_min_{side}'):.2f}-{getattr(row, f'solved_ratio_max_{side}'):.2f})")  # fmt: skip

    within = 0
    for row in merged.itertuples():
        inside = (row.solved_ratio_min_b <= row.solved_ratio_mean_a <= row.solved_ratio_max_b
                  and row.solved_ratio_min_a <= row.solved_ratio_mean_b <= row.solved_ratio_max_a)  # fmt: skip
        within += inside
        difference = row.solved_ratio_mean_b - row.solved_ratio_mean_a
        lines.append(f"| {row.variant} | {row.n_joints} | {cell(row, 'a')} | {cell(row, 'b')} | {difference:+.3f} | "
                     f"{'yes' if inside else '**no**'} |")  # fmt: skip
    lines.append("")
    lines.append(f"{within} of {len(merged)} cells within each other's seed range; solved ratio, mean ± std "
                 f"(lowest-highest seed).")  # fmt: skip
    return "\n".join(lines) + "\n"


def compare_5_1(first: Path, second: Path) -> str:
    """Two archives' Table 5.1 group by group: each selected model's inputs (``features``), validation loss and the
    epoch it was reached at; ``–`` where an archive lacks the group."""
    keys = ["kind", "loss", "n_joints", "latent_dim"]
    a, b = _read(first, "table_5_1.csv"), _read(second, "table_5_1.csv")
    merged = a.merge(b, on=keys, how="outer", suffixes=("_a", "_b"), validate="one_to_one")
    lines = [
        f"| kind | loss | N | latent dim | {first.name}: inputs, validation loss (epoch) | "
        f"{second.name}: inputs, validation loss (epoch) |",
        "|---|---|---|---|---|---|",
    ]

    def cell(row, side: str) -> str:
        loss = getattr(row, f"val_loss_{side}")
        if pd.isna(loss):
            return "–"
        return f"{getattr(row, f'features_{side}')}, {_number(loss, 3)} ({int(getattr(row, f'epoch_{side}')):,})"

    for row in merged.sort_values(keys, kind="stable").itertuples():
        lines.append(f"| {row.kind} | {row.loss} | {row.n_joints} | {_latent_dim(row.latent_dim)} | {cell(row, 'a')} | "
                     f"{cell(row, 'b')} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def against_baseline(folder: Path, *pairs_given: str) -> str:
    """Each latent or supervised row of an archive against its matching baseline (``ikrl.variants.matching_baseline``:
    the same SAC settings, the plain actor), or the pairs given as ``VARIANT:BASELINE``, from its ``per_seed.csv``:
    per N the difference of the solved ratio with its Welch interval and verdict, then across the Ns the
    interquartile means and the probability of improvement with stratified bootstrap intervals
    (``ikrl.comparison``; the bootstrap's settings from the archive's ``run.json``)."""
    from ikrl import comparison
    from ikrl.variants import POLICY_VARIANTS, matching_baseline

    rows = _read(folder, "per_seed.csv")
    stats = json.loads((folder / RUN_INFO).read_text())["stats"]
    ns = rows.groupby("variant")["n_joints"].agg(set)
    # An archive published while its run goes on (status.csv) lacks the pairs not measured yet: named, not refused.
    in_grid = set(_read(folder, STATUS).query("stage == 'sac'")["row"]) if (folder / STATUS).is_file() else set()
    pairs: list[tuple[str, str]] = []
    waiting: list[str] = []
    if pairs_given:
        for given in pairs_given:
            first, _, second = given.partition(":")
            missing = [name for name in (first, second) if name not in ns]
            if missing and set(missing) <= in_grid:
                waiting.append(f"`{first}` against `{second}`")
            elif missing:
                raise ValueError(f"{folder / 'per_seed.csv'} has no rows of {', '.join(missing)} (pair {given!r})")
            elif ns[first] & ns[second]:
                pairs.append((first, second))
            elif in_grid:
                waiting.append(f"`{first}` against `{second}`")
            else:
                raise ValueError(f"{folder / 'per_seed.csv'} has no N with rows of both (pair {given!r})")
    for variant in dict.fromkeys(rows["variant"]) if not pairs_given else ():  # in the archive's order
        baseline = matching_baseline(variant) if variant in POLICY_VARIANTS else None
        if baseline is not None and baseline in ns and ns[variant] & ns[baseline]:
            pairs.append((variant, baseline))
    not_yet = f"Not measured yet at a common N: {', '.join(waiting)}." if waiting else ""
    if not pairs and waiting:
        return not_yet + "\n"
    if not pairs:
        raise ValueError(f"{folder / 'per_seed.csv'} has no latent or supervised row beside its matching baseline")
    rows = _at_common_ns(rows, pairs)
    per_n = comparison.per_n_comparison(rows, pairs, "solved_ratio", stats["confidence"])
    across = comparison.across_n_comparison(
        rows, pairs, "solved_ratio", stats["confidence"], stats["n_resamples"], stats["seed"]
    )
    percent = f"{stats['confidence']:.0%}"
    lines = [
        f"| variant | baseline | N | seeds | variant | baseline | difference [{percent} Welch interval] | verdict |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in per_n.itertuples():
        lines.append(f"| {row.variant} | {row.baseline} | {row.n_joints} | {row.variant_seeds} / {row.baseline_seeds} | "
                     f"{row.variant_mean:.2f} | {row.baseline_mean:.2f} | {row.difference:+.2f} "
                     f"[{row.ci_low:+.2f}, {row.ci_high:+.2f}] | {row.verdict} |")  # fmt: skip
    lines += [
        "",
        f"| variant | baseline | over N | IQM variant | IQM baseline | IQM difference [{percent}] | "
        f"P(variant's run > baseline's) [{percent}] |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in across.itertuples():
        lines.append(f"| {row.variant} | {row.baseline} | {row.n_joints} | {row.variant_iqm:.2f} | {row.baseline_iqm:.2f} | "
                     f"{row.iqm_difference:+.2f} [{row.iqm_difference_ci_low:+.2f}, {row.iqm_difference_ci_high:+.2f}] | "
                     f"{row.probability_of_improvement:.2f} [{row.probability_of_improvement_ci_low:.2f}, "
                     f"{row.probability_of_improvement_ci_high:.2f}] |")  # fmt: skip
    lines += [
        "",
        "Solved ratio. Per N: the difference of the means (variant minus baseline) with Welch's t interval; "
        '"helps" / "hurts" where the interval excludes 0, else "within noise". Across N (each N a task, as '
        f"rliable defines them): the interquartile mean of all runs and the probability of improvement, with "
        f"stratified bootstrap intervals ({stats['n_resamples']:,} resamples, seed {stats['seed']})."
        + (f" {not_yet}" if not_yet else ""),
    ]
    return "\n".join(lines) + "\n"


def _at_common_ns(rows: pd.DataFrame, pairs: list[tuple[str, str]]) -> pd.DataFrame:
    """Each pair's rows at the Ns both its variant and its baseline have (``ikrl.comparison`` compares a variant
    at each of its Ns, and refuses one its baseline lacks)."""
    keep = []
    for variant, baseline in pairs:
        common = set(rows.loc[rows["variant"] == variant, "n_joints"]) & set(
            rows.loc[rows["variant"] == baseline, "n_joints"]
        )
        keep.append(rows[rows["variant"].isin([variant, baseline]) & rows["n_joints"].isin(common)])
    return pd.concat(keep).drop_duplicates(["variant", "n_joints", "seed"])


def robustness(folder: Path) -> str:
    """The archive's policies off Table 6.1's protocol (its ``robustness.csv``, ``ikrl robustness``): per
    (variant, N) the solved ratio's mean ± std over the seeds in each setting, Table 6.1's first."""
    from ikrl.evaluate import ROBUSTNESS_SETTINGS

    table = _read(folder, "robustness.csv")
    unknown = set(table["setting"]) - set(ROBUSTNESS_SETTINGS)
    if unknown:
        raise ValueError(f"{folder / 'robustness.csv'}: unknown settings {sorted(unknown)}")
    epsilon = {row.setting: row.epsilon for row in table.drop_duplicates("setting").itertuples()}
    where = {s: "grid" if s.startswith("grid") else "eq. 4.4 targets, random starts" for s in ROBUSTNESS_SETTINGS}
    header = " | ".join(f"{where[setting]}, ε = {epsilon[setting]:g}" for setting in ROBUSTNESS_SETTINGS)
    lines = [f"| variant | N | seeds | {header} |", "|---|---|---|" + "---|" * len(ROBUSTNESS_SETTINGS)]
    cells = table.groupby(["variant", "n_joints"], sort=False)
    for (variant, n_joints), cell in cells:
        by_setting = cell.groupby("setting")["solved_ratio"]
        means, stds = by_setting.mean(), by_setting.std()
        values = " | ".join(
            f"{means[s]:.2f}" + ("" if pd.isna(stds[s]) else f" ± {stds[s]:.2f}") for s in ROBUSTNESS_SETTINGS
        )
        lines.append(f"| {variant} | {n_joints} | {cell['seed'].nunique()} | {values} |")
    lines += [
        "",
        "Solved ratio, mean ± std over the seeds; no policy was retrained. The grid columns roll out from the zero "
        "pose as Table 6.1 does; the last draws as many targets by eq. 4.4, each from a start pose of uniform "
        "random angles, both seeded by the policy's training seed.",
    ]
    return "\n".join(lines) + "\n"


# Analysis columns that count (targets, steps): whole numbers shown as such.
COUNT_COLUMNS = {"far_targets", "max_steps"}


def _first_cells(
    tables: list[pd.DataFrame], keys: list[str], what: str, variants: Sequence[str] | None, folders: Sequence[Path]
) -> pd.DataFrame:
    """Rows of several archives' tables (each with ``source``, its archive's place in the list): each cell
    (``keys``) from the first archive that has it, ``variants`` only (in that order, else every variant by name;
    ValueError naming ``what`` of a variant no archive has), by cell."""
    table = pd.concat(tables, ignore_index=True)
    table = table.merge(table.drop_duplicates(keys)[[*keys, "source"]], on=[*keys, "source"])
    if variants is None:
        return table.sort_values(keys, kind="stable")
    if unknown := [v for v in variants if v not in set(table["variant"])]:
        raise ValueError(f"no archive of {', '.join(map(str, folders))} has {what} of {', '.join(unknown)}")
    order = {name: i for i, name in enumerate(variants)}
    table = table[table["variant"].isin(variants)]
    return table.sort_values(keys, key=lambda c: c.map(order) if c.name == "variant" else c, kind="stable")


def _analysis_table(
    folders: Sequence[Path],
    name: str,
    columns: dict[str, str],
    note: Callable[[pd.DataFrame], str],
    variants: Sequence[str] | None = None,
) -> str:
    """One analysis (``analyses/<name>/``) per (variant, N), or per N for an analysis of the task, over one or more
    archives: each cell from the first archive listed that has it (named in a column when several are given), each
    column's mean ± std over the seeds; "–" for a column a cell's files lack, and no column where no cell has it.
    ``variants``: only these, in this order (else every variant, by name)."""
    from ikrl.archive import ANALYSES_FOLDER, read_analysis, read_run_info

    tables = []
    for source, folder in enumerate(folders):
        table = read_analysis(folder, name)
        if table.empty:
            raise ValueError(f"results archive {folder} has no {ANALYSES_FOLDER}/{name}/ (rule analyses, then publish)")
        tables.append(table.assign(archive=read_run_info(folder)["config_name"], source=source))
    task = "variant" not in tables[0]
    keys = ["n_joints"] if task else ["variant", "n_joints"]  # an analysis of the task: per N
    if task and variants is not None:
        raise ValueError(f"the {name} analysis is of the task (per N): it takes no variants")
    table = _first_cells(tables, keys, f"a {name} file", variants, folders)
    # a column no cell has (a learned model's error where no critic has one) is left out
    columns = {column: title for column, title in columns.items() if column in table and table[column].notna().any()}
    several = len(folders) > 1
    header = ["N", "seeds"] if task else ["variant", "N", "seeds"]
    header += ["archive"] if several else []
    lines = ["| " + " | ".join([*header, *columns.values()]) + " |", "|" + "---|" * (len(header) + len(columns))]
    for key, cell in table.groupby(keys, sort=False):
        values = []
        for column in columns:
            data = cell[column].dropna() if column in cell else pd.Series(dtype=float)
            if data.empty:
                values.append("–")
            elif data.nunique() == 1:  # one seed, or a count every seed shares (the far targets)
                value = data.iloc[0]
                values.append(
                    f"{int(value)}" if float(value).is_integer() and column in COUNT_COLUMNS else f"{value:.2f}"
                )
            else:
                values.append(f"{data.mean():.2f} ± {data.std():.2f}")
        archive = [f"`{cell['archive'].iloc[0]}`"] if several else []
        lines.append("| " + " | ".join([*map(str, key), str(cell["seed"].nunique()), *archive, *values]) + " |")
    return "\n".join([*lines, "", note(table)]) + "\n"


def _recorded_settings(table: pd.DataFrame, folder: Path, name: str, columns: list[str]) -> dict[str, int] | None:
    """The settings an archive's ``name`` analysis files (``table``: ``archive.read_analysis``) record in
    ``columns``: one setting for every cell, else ValueError naming the settings found; None where the files
    predate recording them."""
    if not set(columns) <= set(table):
        return None
    found = table[columns].drop_duplicates()
    if len(found) != 1 or found.isna().any(axis=None):
        raise ValueError(f"{folder}: the {name} files were measured with different settings: "
                         f"{found.to_dict('records')}")  # fmt: skip
    return {column: int(found[column].iloc[0]) for column in columns}


def _gap_settings(table: pd.DataFrame, folder: Path) -> str:
    """What the myopic-gap files were measured with; files without their settings came from the workflow's rule,
    which passes none: the script's defaults."""
    settings = _recorded_settings(table, folder, "myopic_gap", ["steps", "starts", "iterations"])
    if settings is None:
        return "first steps (the defaults of `analyses/myopic_gap.py`)"
    return (f"first {settings['steps']} steps (the argmax from {settings['starts']} starts, "
            f"{settings['iterations']} Adam steps each)")  # fmt: skip


def myopic_gap(*folders: Path, variants: Sequence[str] | None = None) -> str:
    """Where each gamma-0 agent falls short of the one-step optimum (``analyses/myopic_gap.py``)."""
    columns = {
        "action_difference": "mean \\|a* − a_pi\\| a joint",
        "policy_std": "policy's std",
        "reward_given_away": "reward given away per step",
        "critic_prefers_optimum": "critic prefers a*",
        "critic_error_at_policy": "critic error at a_pi",
        "critic_error_at_optimum": "critic error at a*",
        "model_error_at_policy": "model error at a_pi",
        "model_error_at_optimum": "model error at a*",
    }

    def note(table: pd.DataFrame) -> str:
        return (
            f"On the far targets of the grid (the outer quarter of the reach), at every state of the "
            f"{_gap_settings(table, folders[0])} of the deterministic policy: a* is the action that minimises the "
            "distance after one step (projected Adam from random starting actions), a_pi the policy's; their mean "
            "difference a joint in radians, and the policy's standard deviation a joint (before its tanh). Reward "
            "given away: "
            "r(a*) − r(a_pi); critic prefers a*: the share of states where min_j Q_j(a*) > min_j Q_j(a_pi); critic "
            "error: |min_j Q_j − r|; model error: the learned forward model's |f(s, a) − FK(q + a)| (critics with one). "
            "Distances in segment lengths (rewards times N), mean ± std over the seeds."
        )

    return _analysis_table(folders, "myopic_gap", columns, note, variants)


def _episode_length(table: pd.DataFrame, folder: Path) -> str:
    """The episode length the arm-extension files rolled out for; files without it came from the workflow's rule,
    which passes the config's."""
    settings = _recorded_settings(table, folder, "arm_extension", ["n_time_steps"])
    return "the config's episode length" if settings is None else f"the episode's {settings['n_time_steps']} steps"


def arm_extension(*folders: Path, variants: Sequence[str] | None = None) -> str:
    """How far each policy stretches the arm toward the far targets (``analyses/arm_extension.py``)."""
    columns = {
        "far_targets": "far targets",
        "solved": "solved",
        "closest": "closest distance",
        "target_r": "target r/R",
        "closest_r": "r/R at the closest point",
        "radial_shortfall": "radial shortfall",
        "r_after_5": "r/R after 5 steps",
        "r_after_20": "20",
        "r_after_400": "400",
    }

    def note(table: pd.DataFrame) -> str:
        return (
            "The policies rolled out deterministically on the far targets of the grid (the outer quarter of the reach R) "
            f"for {_episode_length(table, folders[0])}: the share solved, the closest distance, the targets' radius and the end "
            "effector's at its closest point (both over R), how far short of the target's radius it stays there, and "
            "the end effector's mean radius (over R) after 5, 20 and 400 steps (an arm that has ended counts where it "
            "ended), mean ± std over the seeds."
        )

    return _analysis_table(folders, "arm_extension", columns, note, variants)


def myopic_optimum(*folders: Path) -> str:
    """The task's one-step optimum rolled out on the grid (``analyses/myopic_optimum.py``), at each N an archive's
    gamma-0 agents train."""
    columns = {"solved": "solved", "solved_q4": "outer quarter solved", "closest": "closest distance",
               "mean_steps": "steps to success (mean)", "max_steps": "(most)", "outer_r_after_1": "outer r/R after 1 step",
               "outer_r_after_2": "2", "outer_r_after_3": "3"}  # fmt: skip

    def note(table: pd.DataFrame) -> str:
        settings = _recorded_settings(table, folders[0], "myopic_optimum", ["grid_size", "n_time_steps", "starts",
                                                                         "iterations"])  # fmt: skip
        assert settings is not None  # the script records them in every file
        return (f"The policy a perfect gamma-0 critic acts by: at every step the action in [−1, 1]^N that brings the "
                f"end effector closest to the target (projected Adam from {settings['starts']} random starting "
                f"actions and a = 0, {settings['iterations']} steps each), rolled out from the zero pose to every "
                f"target of the {settings['grid_size']} × {settings['grid_size']} grid for at most "
                f"{settings['n_time_steps']} steps: the share solved, on the outer quarter of the reach R too, the "
                "closest distance, the steps it took, and the outer quarter's mean end-effector radius (over R) "
                "after the first steps, while the arm folds and unfolds.")  # fmt: skip

    return _analysis_table(folders, "myopic_optimum", columns, note)


def perfect_critic(*folders: Path) -> str:
    """The config's actor trained against the true one-step reward in place of a learned critic
    (``analyses/perfect_critic.py``), at each N an archive's gamma-0 agents train on Alg. 1's schedule."""
    columns = {"solved": "solved", "solved_q4": "outer quarter solved", "closest": "closest distance",
               "training_success": "training episodes solved"}  # fmt: skip

    def note(table: pd.DataFrame) -> str:
        settings = _recorded_settings(table, folders[0], "perfect_critic", ["updates", "batch_size"])
        assert settings is not None  # the script records them in every file
        hidden = ", ".join(sorted(set(table["actor_hidden"].astype(str)))).replace("-", ", ")
        return (f"SAC's plain actor ([{hidden}]) trained by gradient ascent on the true one-step reward through the "
                f"forward kinematics, SAC's policy step with its learned critic replaced by what a gamma-0 critic "
                f"should learn, on the states of its own roll-outs to eq. 4.4's targets: {settings['updates']:,} "
                f"updates of batch {settings['batch_size']} at the config's actor learning rate, the config's budget; "
                "then its deterministic policy on Table 6.1's grid. Mean ± std over the seeds.")  # fmt: skip

    return _analysis_table(folders, "perfect_critic", columns, note)


def training_success(*folders: Path, variants: Sequence[str] | None = None) -> str:
    """How often each cell's training episodes reached the target, per tenth of its episodes (``training.csv``),
    over one or more archives: each cell from the first that has it, mean over its seeds."""
    from ikrl.archive import TENTHS, TRAINING, read_run_info

    tables = []
    for source, folder in enumerate(folders):
        if not (folder / TRAINING).is_file():
            raise ValueError(f"results archive {folder} has no {TRAINING} (publish writes it from the histories)")
        tables.append(_read(folder, TRAINING).assign(archive=read_run_info(folder)["config_name"], source=source))
    keys = ["variant", "n_joints"]
    table = _first_cells(tables, keys, "training", variants, folders)
    several = len(folders) > 1
    header = ["variant", "N", "seeds", *(["archive"] if several else []), *map(str, range(1, TENTHS + 1))]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for (variant, n_joints), cell in table.groupby(keys, sort=False):
        by_tenth = cell.groupby("tenth")["success"].mean().reindex(range(1, TENTHS + 1))
        values = ["–" if pd.isna(value) else f"{value:.2f}" for value in by_tenth]
        archive = [f"`{cell['archive'].iloc[0]}`"] if several else []
        lines.append("| " + " | ".join([variant, str(n_joints), str(cell["seed"].nunique()), *archive, *values]) + " |")
    lines += ["", "The share of training episodes that reached the target (within ε; targets drawn by eq. 4.4, the "
              "exploring policy), in each tenth of a run's episodes (1: the first tenth), mean over the seeds; `–`: a "
              "run of fewer than ten episodes."]  # fmt: skip
    return "\n".join(lines) + "\n"


def _budget(runs: pd.DataFrame) -> str:
    """A cell's training budget from its seeds' rows of ``per_seed.csv``: what every seed ran alike, the env steps
    (a step budget, whose episodes vary) or the episodes (an episode budget, whose env steps vary), or both."""
    alike = [f"{int(runs[column].iloc[0]):,} {unit}" for column, unit in (("episodes", "episodes"),
             ("env_steps", "env steps")) if runs[column].nunique() == 1]  # fmt: skip
    return ", ".join(alike) or "–"


def headline(*folders: Path, protocol: Sequence[Path] | None = None) -> str:
    """Per cell of the thesis's Table 6.1: its value; ours at Table 9.3's settings, the thesis's own row (its
    variant name) from the first of the ``protocol`` archives that has it (default: the thesis config's archive,
    run.json's config name ``thesis``, where it is among ``folders``; given, archives of runs at the thesis's own
    settings for that row, e.g. an overlay that adds variants beside it); and the best documented setting, the
    highest mean solved ratio at that N over every archive given, among the variants that act as the thesis's row
    does (the same actor and latent model, any SAC settings: ``ikrl.variants.thesis_row``), with its config,
    budget and seeds."""
    from ikrl.archive import read_run_info
    from ikrl.tables import THESIS_TABLE_6_1
    from ikrl.variants import POLICY_VARIANTS, thesis_row

    if not folders:
        raise ValueError("block kind 'headline' needs one or more archive folders")

    def cells_of(folder: Path) -> pd.DataFrame:
        table = _read(folder, "table_6_1.csv")
        table = table[table["variant"].isin(list(POLICY_VARIANTS))].copy()
        table["row"] = table["variant"].map(thesis_row)
        table["archive"], table["folder"] = read_run_info(folder)["config_name"], str(folder)
        return table

    tables = [cells_of(folder) for folder in folders]
    if protocol is None:
        protocol_tables = [table for table in tables if not table.empty and table["archive"].iloc[0] == "thesis"]
    else:
        protocol_tables = [cells_of(folder) for folder in protocol]
    own = pd.concat(protocol_tables, ignore_index=True).drop_duplicates(["variant", "n_joints"]) if protocol_tables \
        else None  # fmt: skip
    cells = pd.concat(tables, ignore_index=True)
    per_seed = {str(folder): _read(folder, "per_seed.csv") for folder in folders}

    header = ["thesis row", "N", "thesis (one seed)"]
    header += ["ours, Table 9.3's settings"] if own is not None else []
    header += ["best documented: solved ratio [95 % CI]", "variant", "config", "budget", "seeds"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for (row, n_joints), (thesis, _) in THESIS_TABLE_6_1.items():
        values = [row, str(n_joints), f"{thesis:.2f}"]
        if own is not None:
            cell = own[(own["variant"] == row) & (own["n_joints"] == n_joints)]
            values.append("–" if cell.empty else f"{cell['solved_ratio_mean'].iloc[0]:.2f} ({cell['n_seeds'].iloc[0]})")
        candidates = cells[(cells["row"] == row) & (cells["n_joints"] == n_joints)]
        if candidates.empty:
            values += ["–"] * 5
        else:
            best = candidates.loc[candidates["solved_ratio_mean"].idxmax()]
            runs = per_seed[best["folder"]]
            runs = runs[(runs["variant"] == best["variant"]) & (runs["n_joints"] == n_joints)]
            values += [f"{best['solved_ratio_mean']:.2f} [{_number(best['solved_ratio_ci_low'])}, "
                       f"{_number(best['solved_ratio_ci_high'])}]", f"`{best['variant']}`", f"`{best['archive']}`",
                       _budget(runs), str(int(best["n_seeds"]))]  # fmt: skip
        lines.append("| " + " | ".join(values) + " |")
    names = ", ".join(f"`{table['archive'].iloc[0]}`" for table in tables if not table.empty)
    lines += ["", f"Solved ratio, Table 6.1's protocol. Best documented: the highest mean over the archives {names} "
              "among the variants that act as the thesis's row does (its actor and latent model, any SAC settings; "
              "`_kinematic`: a critic handed the arm's forward kinematics)."]  # fmt: skip
    if own is not None:
        sources = ", ".join(f"`{table['archive'].iloc[0]}`" for table in protocol_tables if not table.empty)
        lines[-1] += (f" Table 9.3's settings: the thesis's own row, from the first of {sources} that has it (seeds in "
                      "brackets")  # fmt: skip
        for table in protocol_tables:
            status_file = Path(table["folder"].iloc[0], STATUS) if not table.empty else None
            if status_file is not None and status_file.is_file():  # published while its run goes on (ikrl.progress)
                status = _read(status_file.parent, STATUS)
                sac = status[status["stage"] == "sac"]
                lines[-1] += (f"; `{table['archive'].iloc[0]}`: {int(sac['measured'].astype(bool).sum())} of its "
                              f"{len(sac)} cells measured")  # fmt: skip
        lines[-1] += "; `–`: in none of them)."
    return "\n".join(lines) + "\n"


def status(folder: Path) -> str:
    """What an archive published while its run goes on holds (its ``status.csv``, ``ikrl.progress``): per row of
    the config's grid, the Ns measured with all their seeds and those not yet."""
    table = _read(folder, "status.csv")
    stages = {"sac": "SAC", "solver": "solver", "latent": "latent model"}
    lines = ["| stage | row | seeds per cell | measured at N | not yet at N |", "|---|---|---|---|---|"]
    keys = ["stage", "row", "latent_dim"]
    for (stage, row, dim), cells in table.groupby(keys, sort=False, dropna=False):
        name = f"`{row}`" if stage != "latent" else row.replace("_", " ", 1) + ("" if pd.isna(dim) or int(dim) == 0
                                                                             else f", latent dim {int(dim)}")  # fmt: skip
        done = cells["measured"].astype(bool)
        ns = [", ".join(str(n) for n in cells.loc[mask, "n_joints"]) or "–" for mask in (done, ~done)]
        lines.append(f"| {stages[stage]} | {name} | {int(cells['seeds'].iloc[0])} | {ns[0]} | {ns[1]} |")
    measured = table[table["measured"].astype(bool)]
    lines += ["", f"{len(measured)} of the config's {len(table)} cells measured: a cell counts once the outputs of "
              "all its seeds exist (a policy's or a solver's evaluation, a latent model's `best.pt`)."]  # fmt: skip
    return "\n".join(lines) + "\n"


def at_n(n_joints: str, reference: str, *folders: Path) -> str:
    """Every archive's cells at one N side by side (``at-n N VARIANT FOLDER...``): per (config, variant) its solved
    ratio over the seeds, the difference from ``VARIANT`` of the first folder with its Welch interval, the budget
    its seeds ran and its training job's CPU-hours (one population job; several where the seeds were split), so a
    setting that spends more compute is seen at its cost."""
    from ikrl.archive import read_run_info
    from ikrl.comparison import verdict, welch_interval

    if not n_joints.isdigit() or not folders:
        raise ValueError(f"block kind 'at-n' takes N, the reference variant and archive folders, got {n_joints!r}")
    n = int(n_joints)
    infos = [read_run_info(folder) for folder in folders]
    cells = []
    for folder, info in zip(folders, infos):
        runs = _read(folder, "per_seed.csv")
        runs = runs[runs["n_joints"] == n]
        cells += [(info["config_name"], variant, rows) for variant, rows in runs.groupby("variant", sort=False)
                  if rows["episodes"].notna().any()]  # fmt: skip
    first = infos[0]["config_name"]
    base = [rows for name, variant, rows in cells if name == first and variant == reference]
    if not base:
        raise ValueError(f"{folders[0] / 'per_seed.csv'} has no rows of {reference} at N = {n}")
    confidence = float(infos[0]["stats"]["confidence"])
    percent = f"{confidence:.0%}"
    lines = [f"| config | variant | seeds | solved ratio mean ± std | seed range | difference from `{reference}` "
             f"(`{first}`) [{percent} Welch interval] | budget | training CPU-hours |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, variant, rows in cells:
        ratio = rows["solved_ratio"]
        if name == first and variant == reference:
            difference = "(reference)"
        else:
            interval = welch_interval(ratio.to_numpy(), base[0]["solved_ratio"].to_numpy(), confidence)
            difference = (f"{interval.difference:+.2f} [{interval.ci_low:+.2f}, {interval.ci_high:+.2f}] "
                          f"{verdict(interval.ci_low, interval.ci_high)}")  # fmt: skip
        cpu = rows.drop_duplicates("population_seeds")["train_cpu_seconds"].sum() / 3600
        lines.append(f"| `{name}` | `{variant}` | {len(rows)} | {ratio.mean():.2f} ± {ratio.std(ddof=1):.2f} | "
                     f"{ratio.min():.2f}-{ratio.max():.2f} | {difference} | {_budget(rows)} | {_number(cpu, 2)} |")  # fmt: skip
    lines += ["", f"Solved ratio at N = {n}, Table 6.1's protocol. CPU-hours: the training job's `benchmark:` file "
              "and, for a job resumed after an interruption, the earlier attempts its ledger recorded "
              "([faults](../faults.md); an archive from before the ledger: the last attempt only)."]  # fmt: skip
    return "\n".join(lines) + "\n"


def by_n(variants: str, *folders: Path) -> str:
    """Each listed variant's solved ratio at every N (``by-n VARIANT,VARIANT... FOLDER...``), beside the thesis's
    value of the Table 6.1 row it acts as (``ikrl.variants.thesis_row``): per N the cell of the first archive listed
    that has it, with its interval and seeds, and per row which archive each N comes from at what budget. An
    overlay may train a variant under its own name with other settings, so the archive is named with the cell."""
    from ikrl.archive import read_run_info
    from ikrl.tables import THESIS_TABLE_6_1
    from ikrl.variants import POLICY_VARIANTS, thesis_row

    names = [name for name in variants.split(",") if name]
    if unknown := [name for name in names if name not in POLICY_VARIANTS]:
        raise ValueError(f"block kind 'by-n' takes SAC variants, comma-separated; unknown: {', '.join(unknown)}")
    if not names or not folders:
        raise ValueError(
            f"block kind 'by-n' takes a comma-separated list of variants and archive folders, got {variants!r}"
        )
    cells: dict[tuple[str, int], tuple[str, pd.Series, pd.DataFrame]] = {}
    for folder in folders:
        config = read_run_info(folder)["config_name"]
        table, runs = _read(folder, "table_6_1.csv"), _read(folder, "per_seed.csv")
        for _, cell in table[table["variant"].isin(names)].iterrows():
            key = (cell["variant"], int(cell["n_joints"]))
            if key not in cells:
                seeds = runs[(runs["variant"] == key[0]) & (runs["n_joints"] == key[1])]
                cells[key] = (config, cell, seeds)
    if missing := [name for name in names if not any(variant == name for variant, _ in cells)]:
        raise ValueError(f"no archive of {', '.join(map(str, folders))} has a cell of {', '.join(missing)}")
    rows = list(dict.fromkeys(thesis_row(name) for name in names))
    ns = sorted({n for _, n in cells} | {n for row, n in THESIS_TABLE_6_1 if row in rows})
    lines = ["| variant | " + " | ".join(f"N = {n}" for n in ns) + " | archive (budget): N |",
             "|---|" + "---|" * (len(ns) + 1)]  # fmt: skip
    for row in rows:
        published = [f"{THESIS_TABLE_6_1[(row, n)][0]:.2f}" if (row, n) in THESIS_TABLE_6_1 else "–" for n in ns]
        lines.append(f"| thesis, `{row}` (one seed) | " + " | ".join(published) + " | the thesis's Table 6.1 |")
    for name in names:
        values: list[str] = []
        sources: dict[tuple[str, str], list[str]] = {}
        for n in ns:
            if (name, n) not in cells:
                values.append("–")
                continue
            config, cell, seeds = cells[(name, n)]
            values.append(f"{cell['solved_ratio_mean']:.2f} [{_number(cell['solved_ratio_ci_low'])}, "
                          f"{_number(cell['solved_ratio_ci_high'])}] ({int(cell['n_seeds'])})")  # fmt: skip
            sources.setdefault((config, _budget(seeds)), []).append(str(n))
        where = "; ".join(f"`{config}` ({budget}): {', '.join(found)}" for (config, budget), found in sources.items())
        lines.append(f"| `{name}` | " + " | ".join(values) + f" | {where} |")
    lines += ["", "Solved ratio, Table 6.1's protocol: mean [95 % bootstrap interval] (seeds); `–`: not in the "
              "archives given. Each cell from the first archive listed that has it."]  # fmt: skip
    return "\n".join(lines) + "\n"


RENDERERS: dict[str, Callable[..., str]] = {
    "headline": headline,
    "at-n": at_n,
    "by-n": by_n,
    "status": status,
    "table-6-1": table_6_1,
    "table-5-1": table_5_1,
    "latent-runs": latent_runs,
    "table-5-2": table_5_2,
    "cost": cost,
    "compare-6-1": compare_6_1,
    "compare-5-1": compare_5_1,
    "against-baseline": against_baseline,
    "robustness": robustness,
    "myopic-gap": myopic_gap,
    "arm-extension": arm_extension,
    "myopic-optimum": myopic_optimum,
    "perfect-critic": perfect_critic,
    "training-success": training_success,
}
# Kinds whose first words are no folders: at-n's N and reference variant, by-n's variants.
LEADING_WORDS = {"at-n": 2, "by-n": 1}


# The ``KEY=VALUE,VALUE`` words a kind takes: ``variants=`` (only those variants' cells, in that order) and
# ``protocol=`` (the archives of the thesis's own settings, folders).
KEYWORDS = {"variants": {"myopic-gap", "arm-extension", "training-success"}, "protocol": {"headline"}}


def render_block(spec: str, root: Path) -> str:
    """The text of one block: ``spec`` is ``KIND FOLDER... [VARIANT:BASELINE...] [KEY=VALUE,...]``, the folders
    relative to ``root`` (pairs: ``against-baseline`` only; ``KEY=``: the kinds ``KEYWORDS`` gives it)."""
    kind, *words = spec.split()
    if kind not in RENDERERS:
        raise ValueError(f"unknown block kind {kind!r}; known: {', '.join(RENDERERS)}")
    options: dict[str, list] = {}
    for word in [word for word in words if "=" in word]:
        key, _, value = word.partition("=")
        if kind not in KEYWORDS.get(key, ()) or key in options:
            allowed = "; ".join(f"{k}=: {', '.join(sorted(kinds))}" for k, kinds in KEYWORDS.items())
            raise ValueError(f"block kind {kind!r} takes no {word} (once each, {allowed})")
        names = [name for name in value.split(",") if name]
        options[key] = [root / name for name in names] if key == "protocol" else names
        words.remove(word)
    if options:
        return RENDERERS[kind](*(root / word for word in words), **options)
    leading = LEADING_WORDS.get(kind, 0)  # the words a kind takes before its folders
    if len(words) <= leading:
        raise ValueError(f"block kind {kind!r} takes {leading} word(s) before its archive folders, got {spec!r}")
    if leading:
        return RENDERERS[kind](*words[:leading], *(root / word for word in words[leading:]))
    pairs = [word for word in words if ":" in word]
    if pairs and kind != "against-baseline":
        raise ValueError(f"block kind {kind!r} takes folders only, not {' '.join(pairs)}")
    return RENDERERS[kind](*(root / word for word in words if ":" not in word), *pairs)


def render_page(text: str, root: Path, page: str = "page") -> tuple[str, list[str]]:
    """``text`` with every block rendered afresh, and the blocks that changed (as ``line N: SPEC``)."""
    stale: list[str] = []

    def replace(match: re.Match) -> str:
        line = text.count("\n", 0, match.start()) + 1
        try:
            body = render_block(match["spec"], root)
        except KeyError as error:  # a key the block reads, missing from its archive's run.json (or a column)
            raise ValueError(f"{page}, line {line}, block '{match['spec']}': its data lacks {error}") from None
        except (ValueError, TypeError, OSError) as error:
            raise ValueError(f"{page}, line {line}, block '{match['spec']}': {error}") from None
        if body != match["body"]:
            stale.append(f"line {line}: {match['spec']}")
        return f"{match.group(1)}{body}{match.group(4)}"

    return BLOCK.sub(replace, text), stale


def render_pages(
    pages: list[str | os.PathLike], root: str | os.PathLike = ".", check: bool = False
) -> dict[str, list[str]]:
    """Render every block of ``pages``; return, per page that changed, its changed blocks (with ``check``:
    the blocks that would change; nothing is written)."""
    changed = {}
    for page in pages:
        path = Path(page)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as error:
            raise ValueError(f"page {page}: {getattr(error, 'strerror', None) or error}") from None
        rendered, stale = render_page(text, Path(root), str(page))
        if stale:
            changed[str(page)] = stale
            if not check:
                path.write_text(rendered)
    return changed
