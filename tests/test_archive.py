"""The results archive (ikrl.archive): what `snakemake publish` writes, and the check that its Table 6.1 is what
its per-seed summary gives, for the smoke run and for every archive committed under docs/results/."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest
import yaml
from workflow_run import PROJECT, SMOKE, TABLE

from ikrl import archive, cli, figure_catalogue, grid
from ikrl.evaluate import ROBUSTNESS_SETTINGS
from ikrl.paths import ReportFiles, ResultFiles
from ikrl.tables import read_evaluations

COMMITTED = sorted(path.parent for path in (PROJECT / "docs" / "results").glob(f"*/{archive.RUN_INFO}"))


def smoke_archive(project: Path) -> Path:
    return project / "docs" / "results" / "smoke"


def test_publish_writes_the_archive_of_the_run(smoke_run):
    project, _ = smoke_run
    folder = smoke_archive(project)
    settings = yaml.safe_load((project / SMOKE).read_text())
    # the tables as the workflow wrote them
    for table in [TABLE, *figure_catalogue.report_tables(settings)]:
        assert (folder / Path(table).name).read_bytes() == (project / table).read_bytes()
    # a row per run of Table 6.1, with the numbers its evaluation file gives
    per_seed = pd.read_csv(folder / archive.PER_SEED)
    assert tuple(per_seed.columns) == archive.PER_SEED_COLUMNS
    runs = [*grid.solver_runs(settings), *grid.sac_runs(settings)]
    assert len(per_seed) == len(runs)
    variant, n_joints, seed = grid.sac_runs(settings)[-1]
    files = ResultFiles(settings["name"])
    row = per_seed.query("variant == @variant and n_joints == @n_joints and seed == @seed").iloc[0]
    evaluated = read_evaluations([project / files.evaluation(variant, n_joints, seed)]).iloc[0]
    assert row.solved_ratio == evaluated.solved_ratio and row.min_distance == evaluated.min_distance
    history = pd.read_csv(project / files.history(variant, n_joints, seed))
    assert row.env_steps == history["env_steps"].iloc[-1] and row.episodes == history["episode"].iloc[-1]
    assert row.train_wall_seconds > 0 and row.population_seeds == "-".join(map(str, settings["sac"]["seeds"]))
    solvers = per_seed[per_seed["variant"].isin(settings["solvers"]["variants"])]
    assert solvers[["env_steps", "train_wall_seconds"]].isna().all().all()
    # how often each run's training episodes reached the target, per tenth of its episodes: every episode once
    training = pd.read_csv(folder / archive.TRAINING)
    assert set(zip(training["variant"], training["n_joints"], training["seed"])) == set(grid.sac_runs(settings))
    run = training.query("variant == @variant and n_joints == @n_joints and seed == @seed")
    assert run["episodes_from"].iloc[0] == 1 and run["episodes_to"].iloc[-1] == len(history)
    assert (run["episodes_from"].to_numpy()[1:] == run["episodes_to"].to_numpy()[:-1] + 1).all()
    sizes = run["episodes_to"] - run["episodes_from"] + 1
    assert (run["success"] * sizes).sum() == pytest.approx(history["success"].sum())
    # where it ran and how the intervals were made; the cost per rule; the figures the page embeds
    info = json.loads((folder / archive.RUN_INFO).read_text())
    assert info["config_name"] == "smoke" and info["stats"]["n_resamples"] == settings["stats"]["n_resamples"]
    assert info["cpu_model"] and info["cpus"] >= 1
    assert set(info["cpu_isa"]) <= set(archive.CPU_ISA_FLAGS) and "cpu_family" in info  # "AMD EPYC" is many CPUs
    # every trained policy off Table 6.1's protocol (rule robustness): a row per (policy, setting)
    robustness = pd.read_csv(folder / "robustness.csv")
    policies = per_seed[~per_seed["variant"].isin(settings["solvers"]["variants"])]
    assert len(robustness) == len(policies) * len(ROBUSTNESS_SETTINGS)
    on_grid = robustness[robustness["setting"] == "grid"].merge(policies, on=["variant", "n_joints", "seed"])
    assert len(on_grid) == len(policies)
    assert (on_grid["solved_ratio_x"] == on_grid["solved_ratio_y"]).all()  # the grid row is Table 6.1's
    job_times = pd.read_csv(folder / archive.JOB_TIMES)
    assert {"train_sac", "evaluate_policy", "table_6_1"} <= set(job_times["rule"]) and (job_times["jobs"] > 0).all()
    figures = {path.name for path in (folder / archive.FIGURES).iterdir()}
    assert figures == {Path(path).name for path in figure_catalogue.published_figures(settings)}
    # the analyses of its policies (rule analyses), as the reports have them
    analyses = sorted(path.relative_to(folder / archive.ANALYSES_FOLDER) for path in folder.glob("analyses/*/*.csv"))
    reports = ReportFiles(settings["name"])
    cells = grid.analysis_cells(settings)
    assert analyses == sorted(Path(name, Path(reports.analysis(name, v, n)).name) for name, v, n in cells)
    for name, v, n in cells:
        assert (folder / archive.ANALYSES_FOLDER / name / Path(reports.analysis(name, v, n)).name).read_bytes() == (
            project / reports.analysis(name, v, n)
        ).read_bytes()
    extension = archive.read_analysis(folder, "arm_extension")
    assert len(extension) == len(policies) and set(zip(extension["variant"], extension["n_joints"])) == set(
        grid.sac_cells(settings)
    )
    # every latent model of every seed, and Table 5.1's selection among them
    latent = pd.read_csv(folder / archive.LATENT_RUNS)
    assert tuple(latent.columns) == archive.LATENT_RUNS_COLUMNS
    assert len(latent) == len(grid.latent_groups(settings)) * len(settings["latent"]["seeds"])
    assert latent["selected"].sum() == len(grid.latent_groups(settings)) == len(pd.read_csv(folder / "table_5_1.csv"))
    archive.check_archive(folder)


def test_check_archive_refuses_a_table_5_1_that_is_not_the_latent_runs_selection(smoke_run, tmp_path):
    folder = shutil.copytree(smoke_archive(smoke_run[0]), tmp_path / "smoke")
    latent = pd.read_csv(folder / archive.LATENT_RUNS)
    keys = ["kind", "loss", "n_joints", "latent_dim"]
    first = latent[keys].fillna(0).iloc[0]
    group = latent[(latent[keys].fillna(0) == first).all(axis=1)]
    assert len(group) > 1, "the smoke config trains each latent group with more than one seed"
    chosen = group.index[group["selected"]][0]
    latent.loc[group.index, "val_loss"] = latent.loc[chosen, "val_loss"] + 1.0  # another seed now has the lowest
    latent.loc[chosen, "val_loss"] += 2.0
    latent.to_csv(folder / archive.LATENT_RUNS, index=False)
    with pytest.raises(ValueError, match=rf"Table 5.1's {first['kind']} {first['loss']} N = {first['n_joints']} .*"
                                         r"lists seed \d+, latent_runs.csv has its lowest validation loss at seed \d+"):  # fmt: skip
        archive.check_archive(folder)


def test_check_archive_names_the_cell_that_differs(smoke_run, tmp_path, capsys):
    folder = shutil.copytree(smoke_archive(smoke_run[0]), tmp_path / "smoke")
    per_seed = pd.read_csv(folder / archive.PER_SEED)
    changed = per_seed.index[per_seed["variant"] == "baseline"][0]
    per_seed.loc[changed, "solved_ratio"] = 1.0 - per_seed.loc[changed, "solved_ratio"] / 2
    per_seed.to_csv(folder / archive.PER_SEED, index=False)
    with pytest.raises(ValueError, match=r"solved_ratio_mean of baseline N = 2 is .*per_seed.csv gives"):
        archive.check_archive(folder)
    # the command: one line, exit 2
    assert cli.main(["check-archive", str(folder)]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "baseline N = 2" in error
    (folder / archive.PER_SEED).unlink()
    with pytest.raises(ValueError, match=r"lacks per_seed.csv"):
        archive.check_archive(folder)


def test_a_failed_publish_leaves_the_archive_as_it_was(smoke_run, tmp_path):
    project, _ = smoke_run
    folder = shutil.copytree(smoke_archive(project), tmp_path / "smoke")
    before = {path.name: path.read_bytes() for path in folder.iterdir() if path.is_file()}
    with pytest.raises(ValueError, match="unreadable or incomplete"):
        archive.publish(folder, config_name="smoke", tables=[project / TABLE], evaluations=[project / TABLE],
                        stats={"confidence": 0.95, "n_resamples": 1000, "seed": 0})  # fmt: skip
    assert {path.name: path.read_bytes() for path in folder.iterdir() if path.is_file()} == before
    assert [path.name for path in tmp_path.iterdir()] == ["smoke"]  # no staging folder left


@pytest.mark.parametrize("folder", COMMITTED, ids=[path.name for path in COMMITTED])
def test_committed_archive_is_consistent(folder):
    """Every number of a committed Table 6.1 is what its per_seed.csv gives (means, stds, intervals, ranges)."""
    archive.check_archive(folder)
    assert sum(path.stat().st_size for path in folder.rglob("*") if path.is_file()) < 10 * 2**20


@pytest.mark.parametrize("name", ["table_6_1.csv", archive.PER_SEED])
def test_check_archive_refuses_a_table_cut_short_naming_it(name, tmp_path):
    """A committed archive with one of its tables cut inside the last row (which still parses, into a shorter
    last number) or left with its header only is refused, naming the file, not recomputed as it reads."""
    folder = shutil.copytree(COMMITTED[0], tmp_path / "archive", ignore=shutil.ignore_patterns("figures"))
    text = (folder / name).read_text()
    (folder / name).write_text(text[:-2])
    with pytest.raises(ValueError, match=f"{name} is unreadable or incomplete: its last line has no newline"):
        archive.check_archive(folder)
    (folder / name).write_text(text.splitlines(keepends=True)[0])
    with pytest.raises(ValueError, match=f"{name} has a header and no rows"):
        archive.check_archive(folder)


def test_publish_refuses_a_table_cut_short_before_writing_anything(tmp_path):
    cut = tmp_path / "table_5_2.csv"
    cut.write_text((COMMITTED[0] / "table_5_2.csv").read_text()[:-2])
    with pytest.raises(ValueError, match=r"table_5_2.csv is unreadable or incomplete: its last line has no newline"):
        archive.publish(tmp_path / "out", config_name="x", tables=[COMMITTED[0] / "table_6_1.csv", cut], evaluations=[cut],
                        stats={"confidence": 0.95, "n_resamples": 1000, "seed": 0})  # fmt: skip
    assert sorted(path.name for path in tmp_path.iterdir()) == ["table_5_2.csv"]  # no archive, no staging folder


def test_publish_refuses_an_analysis_file_out_of_its_place_naming_it(tmp_path):
    stray = tmp_path / "elsewhere" / "baseline_N2.csv"
    stray.parent.mkdir()
    stray.write_text("seed,solved\n0,0.5\n")
    stats = {"confidence": 0.95, "n_resamples": 200, "seed": 0}
    table = COMMITTED[0] / "table_6_1.csv"
    with pytest.raises(ValueError, match=r"elsewhere/baseline_N2.csv: an analysis output is <analysis>/<variant>_N<n>"):
        archive.publish(tmp_path / "out", config_name="x", tables=[table], evaluations=[table], analyses=[stray],
                        stats=stats)  # fmt: skip
    assert not (tmp_path / "out").exists()


def test_publish_refuses_an_out_that_is_a_file_or_tables_without_table_6_1(tmp_path):
    stats = {"confidence": 0.95, "n_resamples": 1000, "seed": 0}
    table = COMMITTED[0] / "table_6_1.csv"
    (tmp_path / "afile").write_text("a file\n")
    with pytest.raises(ValueError, match=r"results archive .*afile is a file; the archive is a folder"):
        archive.publish(tmp_path / "afile", config_name="x", tables=[table], evaluations=[table], stats=stats)
    with pytest.raises(ValueError, match=r"table_5_1.csv hold no table_6_1.csv"):  # not ".out.partial lacks ..."
        archive.publish(tmp_path / "out", config_name="x", tables=[COMMITTED[0] / "table_5_1.csv"],
                        evaluations=[table], stats=stats)  # fmt: skip
    assert sorted(path.name for path in tmp_path.iterdir()) == ["afile"]


@pytest.mark.parametrize(
    ("content", "named"),
    [("{not json", "run.json is no valid JSON: "), ('{"config_name": "x"}', "run.json lacks stats.confidence, ")],
)
def test_check_archive_names_a_run_json_it_cannot_use(content, named, tmp_path):
    folder = shutil.copytree(COMMITTED[0], tmp_path / "archive", ignore=shutil.ignore_patterns("figures"))
    (folder / archive.RUN_INFO).write_text(content)
    with pytest.raises(ValueError, match=named):
        archive.check_archive(folder)


def test_check_archive_names_a_folder_that_is_not_there(tmp_path):
    with pytest.raises(ValueError, match=r"results archive .*nowhere is no folder"):
        archive.check_archive(tmp_path / "nowhere")
