"""What a config's run has measured so far, published while it runs (``ikrl publish-progress``).

A grid that takes days (``config/thesis.yaml``) is read long before it ends. :func:`cell_status` lists every
cell the config asks for, each SAC (variant, N), solver (solver, N) and latent group (kind, loss, N, latent dim),
with how many of its seeds' outputs exist; a cell is measured when all of them do. The jobs write those files
atomically and a failed job leaves none (``ikrl.io.all_or_nothing``), so a file that exists is complete.
:func:`publish_progress` writes the results archive (``ikrl.archive``) of the measured cells: Table 6.1 over them,
Table 5.1 over the measured latent groups, Table 5.2 over the measured SAC cells, ``per_seed.csv``,
``latent_runs.csv``, the job times so far, the analyses made so far (``snakemake analyses``, or one of their
files: of the task, and of the measured cells' policies), the robustness table once every SAC cell is measured
(its one job reads every policy) and ``status.csv``, the whole grid with what is measured.
It only reads
the run's files, so it runs beside the workflow; ``snakemake publish`` writes the whole archive, figures included,
once the run ends.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from ikrl import grid
from ikrl.io import write_csv
from ikrl.paths import ReportFiles, ResultFiles

STATUS_COLUMNS = (
    "stage",  # sac, solver or latent
    "row",  # the SAC variant, the solver, or the latent group's <kind>_<loss>
    "n_joints",
    "latent_dim",  # latent groups only (0: a supervised model)
    "seeds",  # the seeds the config asks for
    "measured_seeds",  # of them, those whose output exists
    "measured",  # all of them
)


def _cells(config: Mapping[str, Any]) -> list[tuple[str, str, int, Any, list[str]]]:
    """(stage, row, N, latent dim, the output of each seed) of every cell, in config order: SAC cells, solvers,
    latent groups."""
    files = ResultFiles(config["name"])
    seeds = config["sac"]["seeds"]
    cells = [("sac", v, n, pd.NA, [files.evaluation(v, n, s) for s in seeds]) for v, n in grid.sac_cells(config)]
    cells += [("solver", solver, n, pd.NA, [files.evaluation(solver, n, seed)])
              for solver, n, seed in grid.solver_runs(config)]  # fmt: skip
    cells += [("latent", f"{kind}_{loss}", n, dim,
               [files.latent_run(kind, loss, n, dim, s, "best.pt") for s in config["latent"]["seeds"]])
              for kind, loss, n, dim in grid.latent_groups(config)]  # fmt: skip
    return cells


def cell_status(config: Mapping[str, Any], root: str | os.PathLike = ".") -> pd.DataFrame:
    """Every cell of the config's grid in config order (SAC cells, solvers, latent groups), with how many of its
    seeds' outputs exist under ``root``: a policy's evaluation, a solver's evaluation, a latent model's
    ``best.pt``."""
    rows = []
    for stage, row, n_joints, latent_dim, paths in _cells(config):
        present = sum(Path(root, path).is_file() for path in paths)
        rows.append((stage, row, n_joints, latent_dim, len(paths), present, present == len(paths)))
    return pd.DataFrame(rows, columns=list(STATUS_COLUMNS)).astype({"latent_dim": "Int64"})


def publish_progress(
    config: Mapping[str, Any], out: str | os.PathLike, *, root: str | os.PathLike = ".", commit: str = ""
) -> Path:
    """Write the results archive of the cells of ``config``'s run (its files under ``root``) measured so far to
    ``out``, with ``status.csv`` (:func:`cell_status`); ValueError where no cell of Table 6.1 is measured yet."""
    from ikrl import archive
    from ikrl.histories import read_log_probs
    from ikrl.latent import select_best
    from ikrl.tables import read_evaluations, table_5_1, table_5_2, table_6_1

    name, root = config["name"], Path(root)
    files, stats = ResultFiles(name), config["stats"]
    status = cell_status(config, root)
    sac = status[status["stage"] == "sac"]
    measured: dict[str, list[Path]] = {"sac": [], "solver": [], "latent": []}
    histories = []
    for (stage, row, n_joints, _, paths), done in zip(_cells(config), status["measured"]):
        if done:
            measured[stage] += [root / path for path in paths]
            if stage == "sac":
                histories += [root / files.history(row, n_joints, s) for s in config["sac"]["seeds"]]
    evaluations = measured["solver"] + measured["sac"]  # the workflow's order: Table 6.1's bootstrap follows it
    if not evaluations:
        raise ValueError(f"no cell of config {name}'s Table 6.1 is measured yet under {root / files.root}")
    confidence, n_resamples, seed = float(stats["confidence"]), int(stats["n_resamples"]), int(stats["seed"])
    settings: dict[str, object] = {"confidence": confidence, "n_resamples": n_resamples, "seed": seed}
    with tempfile.TemporaryDirectory() as tmp:
        table = table_6_1(read_evaluations(evaluations), name, confidence, n_resamples, seed)
        tables = [write_csv(table, Path(tmp, "table_6_1.csv"))]
        if measured["latent"]:
            selection = table_5_1(select_best(measured["latent"]), name)
            tables.append(write_csv(selection, Path(tmp, "table_5_1.csv")))
        if histories:
            last_episodes = int(config["sac"]["log_prob_last_episodes"])
            log_probs = table_5_2(read_log_probs(histories), name, last_episodes, confidence, n_resamples, seed)
            tables.append(write_csv(log_probs, Path(tmp, "table_5_2.csv")))
        robustness = root / ReportFiles(name).robustness
        if robustness.is_file() and len(sac) and sac["measured"].all():  # its job waits for every SAC cell
            tables.append(robustness)
        benchmarks = root / files.root / "benchmarks"
        return archive.publish(out, config_name=name, tables=tables, evaluations=evaluations, histories=histories,
                               benchmarks=benchmarks if benchmarks.is_dir() else None,
                               latent_checkpoints=measured["latent"], stats=settings, commit=commit,
                               status=status, analyses=_analyses(config, root, sac))  # fmt: skip


def _analyses(config: Mapping[str, Any], root: Path, sac: pd.DataFrame) -> list[Path]:
    """The analysis outputs of the run so far (``reports/<config>/analyses/``): of the task at each N, and of the
    policies of each measured SAC cell (``sac``: the SAC rows of :func:`cell_status`)."""
    reports = ReportFiles(config["name"])
    measured = set(zip(sac["row"][sac["measured"]], sac["n_joints"][sac["measured"]]))
    cells = [(name, variant, n) for name, variant, n in grid.analysis_cells(config)
             if variant is None or (variant, n) in measured]  # fmt: skip
    paths = [root / reports.analysis(name, variant, n) for name, variant, n in cells]
    return [path for path in paths if path.is_file()]
