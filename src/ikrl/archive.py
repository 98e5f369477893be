"""The results archive: what a run publishes for people to read, cite and check (``docs/results/<config>/``).

``ikrl publish`` (the workflow's ``publish`` target) writes one folder per config from a finished run:

    table_6_1.csv, table_5_1.csv, table_5_2.csv   the tables as ``ikrl`` wrote them
    per_seed.csv                                  a row per (variant, N, seed): every number of Table 6.1
                                                  can be recomputed from it (``check_archive``)
    robustness.csv                                every policy off Table 6.1's protocol (``ikrl robustness``)
    job_times.csv                                 per rule: jobs, wall and CPU seconds (every attempt), peak memory, jobs resumed
    run.json                                      config, commit, CPU model, torch, the statistics' settings
    figures/*.png                                 the figures its page embeds
    latent_runs.csv                               a row per latent model (every seed of every group): its best
                                                  epoch and losses, and whether Table 5.1 selected it
    status.csv                                    (a run published while it runs, ``ikrl.progress``) every cell
                                                  of the config's grid and whether it is measured

Small files only: the folder is committed. ``check_archive`` recomputes Table 6.1 from ``per_seed.csv`` with
the settings in ``run.json`` and refuses a table that differs, naming the cell.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
import platform
import re
import shutil
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from ikrl import kernels
from ikrl.io import read_table, write_csv
from ikrl.paths import ANALYSES, ANALYSIS_FILE, TASK_ANALYSES

PER_SEED = "per_seed.csv"
JOB_TIMES = "job_times.csv"
RUN_INFO = "run.json"
STATUS = "status.csv"
LATENT_RUNS = "latent_runs.csv"
# A row per latent model trained (its best.pt's metadata, ikrl.latent.select.checkpoint_summary), by group and seed.
LATENT_RUNS_COLUMNS = ("kind", "loss", "n_joints", "latent_dim", "seed", "epoch", "val_loss", "test_loss", "selected")
FIGURES = "figures"
# A row per SAC run and tenth of its training episodes: the share of its episodes (targets drawn by eq. 4.4, the
# exploring policy) that reached the target, from its history; whether training had converged.
TRAINING = "training.csv"
TRAINING_COLUMNS = ("variant", "n_joints", "seed", "tenth", "episodes_from", "episodes_to", "success")
TENTHS = 10
ANALYSES_FOLDER = "analyses"  # analyses/<analysis>/<variant>_N<n>.csv, as reports/<config>/analyses/ has them

# A row per run of Table 6.1, in the order the table read them (its bootstrap resamples in that order).
PER_SEED_COLUMNS = (
    "variant",
    "n_joints",
    "seed",
    "solved_ratio",  # share of the grid's targets reached within epsilon
    "min_distance",  # mean over the grid of the closest the end effector came to its target
    "episodes",  # training episodes the policy reached (empty for a classical solver)
    "env_steps",  # training env steps it reached
    "train_wall_seconds",  # wall time of the training job (a population: shared by its seeds)
    "train_cpu_seconds",  # CPU time of that job
    "population_seeds",  # the seeds that job trained together ("0-1-2")
)
# resumed_jobs: jobs that took several attempts (their times count every attempt, ikrl.attempts);
# unrecorded_jobs: those of them with attempts that kept no ledger (their times count the recorded ones only)
JOB_TIMES_COLUMNS = ("rule", "jobs", "wall_seconds", "max_wall_seconds", "cpu_seconds", "max_rss_mb", "resumed_jobs",
                     "unrecorded_jobs")  # fmt: skip

# Population jobs' benchmark files: <rule>/<variant>_N<n>_seeds<0-1-2>.tsv (workflow/rules/sac.smk).
_POPULATION_BENCHMARK = re.compile(r"(?P<variant>.+)_N(?P<n_joints>\d+)_seeds(?P<seeds>\d+(?:-\d+)*)\.tsv")
# Table 6.1's columns that check_archive recomputes from per_seed.csv.
_RECOMPUTED = (
    "n_seeds", "solved_ratio_mean", "solved_ratio_std", "solved_ratio_ci_low", "solved_ratio_ci_high",
    "solved_ratio_min", "solved_ratio_max", "min_distance_mean", "min_distance_std", "min_distance_ci_low",
    "min_distance_ci_high",
)  # fmt: skip


def read_benchmark(path: str | os.PathLike) -> dict[str, float]:
    """One job's wall seconds ``s``, ``cpu_time`` and peak memory ``max_rss`` (MB) over its attempts: its Snakemake
    benchmark TSV's first row (the last attempt; NaN where Snakemake could not measure, "NA") plus the attempts
    before it that the ledger beside it records (``ikrl.attempts``); ``attempts``, and ``unrecorded`` (0 or 1):
    whether some of them kept no ledger."""
    from ikrl.attempts import earlier_cost

    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle, delimiter="\t"))
    if not rows:
        raise ValueError(f"benchmark file {path} has no data row")

    def number(key: str) -> float:
        try:
            return float(rows[0].get(key, ""))
        except ValueError:
            return math.nan

    seconds = number("s")
    if math.isnan(seconds):
        raise ValueError(f"benchmark file {path} has no wall time (column 's')")
    earlier = earlier_cost(path)
    return {"s": seconds + earlier.wall_seconds, "cpu_time": number("cpu_time") + earlier.cpu_seconds,
            "max_rss": number("max_rss"), "attempts": earlier.attempts + 1,
            "unrecorded": float(earlier.unrecorded)}  # fmt: skip


def job_times(benchmarks: str | os.PathLike) -> pd.DataFrame:
    """Per rule (the first folder under ``benchmarks``, or the file's stem): jobs, total and longest wall
    seconds, total CPU seconds, peak memory (MB), each job over its attempts (``read_benchmark``); the jobs that
    took several attempts, and those of them whose earlier attempts kept no ledger."""
    root = Path(benchmarks)
    files = sorted(root.rglob("*.tsv"))
    if not files:
        raise FileNotFoundError(f"no benchmark files under {root} (has the workflow run there?)")
    by_rule: dict[str, list[dict[str, float]]] = {}
    for path in files:
        parts = path.relative_to(root).parts
        by_rule.setdefault(parts[0] if len(parts) > 1 else path.stem, []).append(read_benchmark(path))
    rows = [
        {
            "rule": rule,
            "jobs": len(found),
            "wall_seconds": round(sum(row["s"] for row in found), 2),
            "max_wall_seconds": round(max(row["s"] for row in found), 2),
            "cpu_seconds": round(float(np.nansum([row["cpu_time"] for row in found])), 2),
            "max_rss_mb": round(float(np.nanmax([row["max_rss"] for row in found])), 1)
            if any(not math.isnan(row["max_rss"]) for row in found)
            else math.nan,
            "resumed_jobs": sum(row["attempts"] > 1 for row in found),
            "unrecorded_jobs": int(sum(row["unrecorded"] for row in found)),
        }
        for rule, found in sorted(by_rule.items())
    ]
    return pd.DataFrame(rows, columns=list(JOB_TIMES_COLUMNS))


def job_times_markdown(table: pd.DataFrame) -> str:
    """``job_times``'s table as Markdown (``ikrl job-times``): per rule jobs, mean and longest wall seconds, CPU
    seconds and peak memory, a row of totals and a line of them."""
    lines = ["| rule | jobs | mean s | max s | CPU s | max RSS MB |", "|---|---|---|---|---|---|"]
    for row in table.itertuples():
        rss = "n/a" if math.isnan(row.max_rss_mb) else f"{row.max_rss_mb:.0f}"
        lines.append(f"| {row.rule} | {row.jobs} | {row.wall_seconds / row.jobs:.1f} | {row.max_wall_seconds:.1f} | "
                     f"{row.cpu_seconds:.0f} | {rss} |")  # fmt: skip
    lines.append(f"| **all** | {table['jobs'].sum()} | | | {table['cpu_seconds'].sum():.0f} | |")
    lines.append("")
    resumed, unrecorded = table["resumed_jobs"].sum(), table["unrecorded_jobs"].sum()
    counted = f", every attempt of the {resumed} jobs resumed after an interruption counted" if resumed else ""
    lower = f" ({unrecorded} of them from attempts that kept no ledger: lower bounds)" if unrecorded else ""
    lines.append(f"{table['jobs'].sum()} jobs, {table['wall_seconds'].sum():,.0f} job-seconds, "
                 f"{table['cpu_seconds'].sum():,.0f} CPU-seconds in total{counted}{lower}.")  # fmt: skip
    return "\n".join(lines)


def training_times(benchmarks: str | os.PathLike) -> pd.DataFrame:
    """Per trained (variant, N, seed): its population job's wall and CPU seconds and seeds, from the
    ``train_sac`` benchmark files."""
    rows = []
    for path in sorted(Path(benchmarks, "train_sac").glob("*.tsv")):
        match = _POPULATION_BENCHMARK.fullmatch(path.name)
        if match is None:
            raise ValueError(f"benchmark file {path} is not named <variant>_N<n>_seeds<seeds>.tsv")
        times = read_benchmark(path)
        for seed in match["seeds"].split("-"):
            rows.append(
                {
                    "variant": match["variant"],
                    "n_joints": int(match["n_joints"]),
                    "seed": int(seed),
                    "train_wall_seconds": times["s"],
                    "train_cpu_seconds": times["cpu_time"],
                    "population_seeds": match["seeds"],
                }
            )
    return pd.DataFrame(
        rows, columns=["variant", "n_joints", "seed", "train_wall_seconds", "train_cpu_seconds", "population_seeds"]
    )


def per_seed_summary(
    evaluations: Iterable[str | os.PathLike],
    histories: Iterable[str | os.PathLike] = (),
    benchmarks: str | os.PathLike | None = None,
) -> pd.DataFrame:
    """``per_seed.csv``: each evaluation's solved ratio and mean closest distance (as Table 6.1 reads them,
    ``ikrl.tables.read_evaluations``), with the training budget its history reached and its training job's
    times. Rows in the evaluations' order."""
    from ikrl.histories import SAC_KEYS, read_sac_history
    from ikrl.tables import read_evaluations

    keys = list(SAC_KEYS)
    runs = read_evaluations(evaluations).drop(columns="path")
    reached = []
    for path in histories:  # each complete: a history cut short would report a budget it did not reach
        last = read_sac_history(path, ["env_steps"]).iloc[-1]
        reached.append({**{k: last[k] for k in keys}, "episodes": last["episode"], "env_steps": last["env_steps"]})
    budgets = pd.DataFrame(reached, columns=[*keys, "episodes", "env_steps"])
    times = training_times(benchmarks) if benchmarks is not None and Path(benchmarks, "train_sac").is_dir() else None
    summary = runs.merge(budgets, on=keys, how="left", validate="one_to_one")
    if times is not None:
        summary = summary.merge(times, on=keys, how="left", validate="one_to_one")
    for column in PER_SEED_COLUMNS:
        if column not in summary:
            summary[column] = np.nan
    summary = summary[list(PER_SEED_COLUMNS)]
    return summary.astype({"episodes": "Int64", "env_steps": "Int64"})


def training_success(histories: Iterable[str | os.PathLike]) -> pd.DataFrame:
    """``training.csv``: per SAC run (its history) and tenth of its episodes (``TRAINING_COLUMNS``), the share of
    those episodes that ended at the target; a run of fewer than ten episodes has a row per episode."""
    from ikrl.histories import SAC_KEYS, read_sac_history

    rows = []
    for path in histories:
        history = read_sac_history(path, ["success"])
        keys = {key: history[key].iloc[0] for key in SAC_KEYS}
        success = pd.to_numeric(history["success"], errors="raise").to_numpy(float)
        edges = np.linspace(0, len(success), TENTHS + 1).round().astype(int)
        for tenth, (start, end) in enumerate(itertools.pairwise(edges), start=1):
            if end > start:
                rows.append({**keys, "tenth": tenth, "episodes_from": int(start) + 1, "episodes_to": int(end),
                             "success": float(success[start:end].mean())})  # fmt: skip
    return pd.DataFrame(rows, columns=list(TRAINING_COLUMNS))


# The instruction-set extensions that pick a CPU's MKL / oneDNN / ATen code paths (docs/reproducibility.md).
CPU_ISA_FLAGS = ("avx2", "avx512f", "avx512_bf16", "amx_bf16")


def machine() -> dict[str, object]:
    """The CPU (``lscpu``'s model name, family and model number, and which of ``CPU_ISA_FLAGS`` it has, from
    /proc/cpuinfo: two CPUs that share a model name, e.g. "AMD EPYC", can differ in all of them), the cores, and
    the kernel dispatch variables set (``ikrl.kernels.DISPATCH_VARIABLES``)."""
    fields = {"model name": platform.processor() or platform.machine(), "cpu family": "", "model": "", "flags": ""}
    try:
        first_processor = Path("/proc/cpuinfo").read_text().split("\n\n", 1)[0]
    except OSError:
        first_processor = ""
    for line in first_processor.splitlines():
        key, _, value = (part.strip() for part in line.partition(":"))
        if key in fields:
            fields[key] = value
    flags = set(fields["flags"].split())
    return {
        "cpu_model": fields["model name"],
        "cpu_family": fields["cpu family"],
        "cpu_model_number": fields["model"],
        "cpu_isa": [flag for flag in CPU_ISA_FLAGS if flag in flags],
        "cpus": os.cpu_count(),
        "kernel_dispatch": kernels.dispatch(),
    }


def publish(
    out: str | os.PathLike,
    *,
    config_name: str,
    tables: Iterable[str | os.PathLike],
    evaluations: Iterable[str | os.PathLike],
    histories: Iterable[str | os.PathLike] = (),
    benchmarks: str | os.PathLike | None = None,
    figures: Iterable[str | os.PathLike] = (),
    analyses: Iterable[str | os.PathLike] = (),
    latent_checkpoints: Iterable[str | os.PathLike] = (),
    stats: dict[str, object],
    commit: str = "",
    status: pd.DataFrame | None = None,
) -> Path:
    """Write the archive of one config's run to ``out`` (replacing what was there) and check it.

    ``stats``: the settings Table 6.1 was made with (confidence, n_resamples, seed), recorded in run.json
    so that ``check_archive`` recomputes the same intervals. ``latent_checkpoints``: every latent model's
    ``best.pt``, summarised in ``latent_runs.csv``. ``status``: for a run not yet finished, its grid's
    cells and which are measured (``ikrl.progress.cell_status``), written as ``status.csv``."""
    folder = Path(out)
    tables = list(tables)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"results archive {folder} is a file; the archive is a folder")
    if "table_6_1.csv" not in {Path(table).name for table in tables}:
        raise ValueError(
            f"the tables {', '.join(map(str, tables))} hold no table_6_1.csv: the archive's Table 6.1, "
            "which check_archive recomputes from its per-seed rows"
        )
    staging = folder.with_name(f".{folder.name}.partial")  # all or nothing: moved into place when complete
    shutil.rmtree(staging, ignore_errors=True)
    (staging / FIGURES).mkdir(parents=True)
    try:
        for table in tables:
            read_table(table)  # complete, with rows: the archive is what the docs render and cite
            shutil.copyfile(table, staging / Path(table).name)
        for figure in figures:
            shutil.copyfile(figure, staging / FIGURES / Path(figure).name)
        for path in analyses:
            name = analysis_name(path)
            read_table(path, ("seed",), what=f"{name} analysis")
            (staging / ANALYSES_FOLDER / name).mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, staging / ANALYSES_FOLDER / name / Path(path).name)
        histories = list(histories)
        write_csv(per_seed_summary(evaluations, histories, benchmarks), staging / PER_SEED)
        if histories:
            write_csv(training_success(histories), staging / TRAINING)
        if benchmarks is not None:
            write_csv(job_times(benchmarks), staging / JOB_TIMES)
        latent_checkpoints = list(latent_checkpoints)
        if latent_checkpoints:
            write_csv(latent_runs(latent_checkpoints), staging / LATENT_RUNS)
        if status is not None:
            write_csv(status, staging / STATUS)
        import torch  # its version only; late, so that a bad table is refused without the import

        info = {"config_name": config_name, "commit": commit, **machine(), "torch": torch.__version__,
                "stats": stats}  # fmt: skip
        (staging / RUN_INFO).write_text(json.dumps(info, indent=2, sort_keys=True) + "\n")
        check_archive(staging)
        shutil.rmtree(folder, ignore_errors=True)
        os.replace(staging, folder)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return folder


def latent_runs(checkpoints: Iterable[str | os.PathLike]) -> pd.DataFrame:
    """``latent_runs.csv``: a row per latent model (``LATENT_RUNS_COLUMNS``) from its checkpoint's metadata, by
    group and seed, ``selected`` where Table 5.1's selection (``ikrl.latent.select_best``) picked it."""
    from ikrl.latent.select import best_of, checkpoint_summary

    rows = [checkpoint_summary(path) for path in sorted({str(Path(path)) for path in checkpoints})]
    chosen = {row["checkpoint"] for row in best_of(rows)}
    table = pd.DataFrame(rows)
    table["selected"] = table["checkpoint"].isin(chosen)
    table["latent_dim"] = pd.array([row["latent_dim"] for row in rows], dtype="Int64")
    table = table.sort_values(["kind", "loss", "n_joints", "latent_dim", "seed"], na_position="first")
    return table[list(LATENT_RUNS_COLUMNS)].reset_index(drop=True)


def analysis_name(path: str | os.PathLike) -> str:
    """The analysis an output file is of, from its place ``.../<analysis>/<variant>_N<n>.csv`` (``.../<analysis>/
    N<n>.csv`` for an analysis of the task, ``TASK_ANALYSES``); ValueError naming the file where it is not there."""
    path = Path(path)
    match = re.fullmatch(ANALYSIS_FILE, path.name)
    if (
        path.parent.name not in ANALYSES
        or match is None
        or (match["variant"] is None) != (path.parent.name in TASK_ANALYSES)
    ):
        raise ValueError(
            f"{path}: an analysis output is <analysis>/<variant>_N<n>.csv, or <analysis>/N<n>.csv for "
            f"{', '.join(TASK_ANALYSES)}, with the analysis one of {', '.join(ANALYSES)}"
        )
    return path.parent.name


def read_analysis(folder: str | os.PathLike, name: str) -> pd.DataFrame:
    """Every file of one analysis in an archive as one table: its rows with ``variant`` (of an analysis of the task:
    none) and ``n_joints`` first, by variant name and then N as a number (N = 2 before N = 10; empty where the
    archive has none)."""
    task = name in TASK_ANALYSES
    cells = []
    for path in Path(folder, ANALYSES_FOLDER, name).glob("*.csv"):
        match = re.fullmatch(ANALYSIS_FILE, path.name)
        if match is None or (match["variant"] is None) != task:
            raise ValueError(f"{path}: not an analysis output ({'N<n>' if task else '<variant>_N<n>'}.csv)")
        cells.append((match["variant"] or "", int(match["n_joints"]), path))
    tables = []
    for variant, n_joints, path in sorted(cells):
        table = read_table(path, ("seed",), what=f"{name} analysis")
        table.insert(0, "n_joints", n_joints)
        if not task:
            table.insert(0, "variant", variant)
        tables.append(table)
    return pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()


def read_run_info(folder: str | os.PathLike) -> dict:
    """An archive's ``run.json``, with the config name and the statistics' settings that Table 6.1 is recomputed
    with; ValueError naming the file where it is unreadable, no JSON or lacks them."""
    path = Path(folder) / RUN_INFO
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise ValueError(f"cannot read {path}: {error.strerror or error}") from None
    except ValueError as error:  # JSONDecodeError, UnicodeDecodeError
        raise ValueError(f"{path} is no valid JSON: {error}") from None
    stats = info.get("stats") if isinstance(info, dict) else None
    lacks = (["config_name"] if not isinstance(info, dict) or "config_name" not in info else []) + [
        f"stats.{key}"
        for key in ("confidence", "n_resamples", "seed")
        if not isinstance(stats, dict) or key not in stats
    ]
    if lacks:
        raise ValueError(f"{path} lacks {', '.join(lacks)} (what Table 6.1 is recomputed with)")
    return info


def recompute_table_6_1(folder: str | os.PathLike) -> pd.DataFrame:
    """Table 6.1 from an archive's ``per_seed.csv`` with the statistics' settings of its ``run.json``."""
    from ikrl.tables import table_6_1

    folder = Path(folder)
    info = read_run_info(folder)
    runs = read_table(folder / PER_SEED, PER_SEED_COLUMNS, what="per-seed summary")
    stats = info["stats"]
    return table_6_1(
        runs[["variant", "n_joints", "seed", "solved_ratio", "min_distance"]],
        config_name=info["config_name"],
        confidence=float(stats["confidence"]),
        n_resamples=int(stats["n_resamples"]),
        seed=int(stats["seed"]),
    )


def check_archive(folder: str | os.PathLike) -> None:
    """Refuse an archive whose ``table_6_1.csv`` is not what its ``per_seed.csv`` gives, naming the cell and
    the column; a missing file is named."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"results archive {folder} is no folder")
    for name in ("table_6_1.csv", PER_SEED, RUN_INFO):
        if not (folder / name).is_file():
            raise ValueError(f"results archive {folder} lacks {name}")
    published = read_table(folder / "table_6_1.csv", ("variant", "n_joints", *_RECOMPUTED), what="Table 6.1")
    recomputed = recompute_table_6_1(folder)

    def cells(table: pd.DataFrame) -> list[tuple[str, int]]:
        return list(zip(table["variant"], table["n_joints"].astype(int)))

    if cells(published) != cells(recomputed):
        raise ValueError(
            f"results archive {folder}: table_6_1.csv has the cells {cells(published)}, "
            f"per_seed.csv gives {cells(recomputed)}"
        )
    if (folder / STATUS).is_file():  # a run published while it runs: Table 6.1 holds its measured cells, no others
        status = read_table(folder / STATUS, ("stage", "row", "n_joints", "measured"), what="status table")
        measured = status[status["measured"].astype(bool) & status["stage"].isin(["sac", "solver"])]
        expected = set(zip(measured["row"], measured["n_joints"].astype(int)))
        if set(cells(published)) != expected:
            raise ValueError(
                f"results archive {folder}: table_6_1.csv has the cells {sorted(cells(published))}, "
                f"{STATUS} marks {sorted(expected)} measured"
            )
    if (folder / LATENT_RUNS).is_file():  # Table 5.1 is the selection the per-model rows give
        _check_selection(folder)
    if (folder / TRAINING).is_file():  # the training of runs the archive evaluated, no others
        training = read_table(folder / TRAINING, TRAINING_COLUMNS, what="training table")
        runs = read_table(folder / PER_SEED, ("variant", "n_joints", "seed"), what="per-seed table")
        keys = ["variant", "n_joints", "seed"]
        if unknown := set(map(tuple, training[keys].drop_duplicates().to_numpy())) - set(
            map(tuple, runs[keys].to_numpy())
        ):
            raise ValueError(f"results archive {folder}: {TRAINING} has runs that {PER_SEED} lacks: {sorted(unknown)}")
    for column in _RECOMPUTED:
        mine, theirs = published[column].to_numpy(float), recomputed[column].to_numpy(float)
        same = np.isclose(mine, theirs, rtol=1e-12, atol=0.0, equal_nan=True)
        if not same.all():
            i = int(np.flatnonzero(~same)[0])
            raise ValueError(
                f"results archive {folder}: table_6_1.csv's {column} of {published['variant'][i]} "
                f"N = {published['n_joints'][i]} is {mine[i]!r}, per_seed.csv gives {theirs[i]!r}"
            )


def _check_selection(folder: Path) -> None:
    """Refuse a ``latent_runs.csv`` whose lowest validation loss per group is not the model Table 5.1 lists."""
    runs = read_table(folder / LATENT_RUNS, LATENT_RUNS_COLUMNS, what="latent runs")
    table = read_table(folder / "table_5_1.csv", ("kind", "loss", "n_joints", "latent_dim", "seed", "val_loss"),
                       what="Table 5.1")  # fmt: skip
    keys = ["kind", "loss", "n_joints", "latent_dim"]
    for frame in (runs, table):
        frame["latent_dim"] = frame["latent_dim"].fillna(0).astype(int)
    best = runs.loc[runs.groupby(keys)["val_loss"].idxmin()]
    selected = runs[runs["selected"].astype(bool)]
    for what, rows in (("has its lowest validation loss at", best), ("marks selected", selected)):
        merged = table.merge(rows, on=keys, how="outer", suffixes=("", "_run"), indicator=True)
        wrong = merged[(merged["_merge"] != "both") | (merged["seed"] != merged["seed_run"])]
        if len(wrong):
            row = wrong.iloc[0]
            listed = "none" if pd.isna(row["seed"]) else f"seed {int(row['seed'])}"
            runs_seed = "none" if pd.isna(row["seed_run"]) else f"seed {int(row['seed_run'])}"
            raise ValueError(
                f"results archive {folder}: Table 5.1's {row['kind']} {row['loss']} N = {int(row['n_joints'])} "
                f"latent dim {int(row['latent_dim'])} lists {listed}, {LATENT_RUNS} {what} {runs_seed}"
            )
