"""A run's results archive while it runs (ikrl.progress, `ikrl publish-progress`): which cells of the config's grid
are measured, and the archive of those, on the smoke run's files with some of them taken away."""

from __future__ import annotations

import shutil

import pandas as pd
import pytest
from workflow_run import SMOKE, TABLE, copy_project

from ikrl import archive, cli, grid, render
from ikrl.paths import ReportFiles, ResultFiles
from ikrl.progress import cell_status, publish_progress


@pytest.fixture
def smoke_config(smoke_run, monkeypatch):
    project, _ = smoke_run
    monkeypatch.chdir(project)  # the schema is read from the project root, as the workflow reads it
    return project, cli._workflow_config([SMOKE])


def test_a_finished_run_is_measured_whole_and_gives_the_workflows_tables(smoke_config, tmp_path):
    project, config = smoke_config
    status = cell_status(config)
    assert status["measured"].all()
    sac = status[status["stage"] == "sac"]
    assert list(zip(sac["row"], sac["n_joints"])) == grid.sac_cells(config)
    assert len(status[status["stage"] == "latent"]) == len(grid.latent_groups(config))
    folder = publish_progress(config, tmp_path / "smoke", commit="abc")
    # the same evaluations in the same order as the workflow's rule: its Table 6.1 to the byte
    assert (folder / "table_6_1.csv").read_bytes() == (project / TABLE).read_bytes()
    published = project / "docs" / "results" / "smoke"
    for name in ("table_5_1.csv", "table_5_2.csv", "robustness.csv", archive.PER_SEED, archive.LATENT_RUNS):
        assert (folder / name).read_bytes() == (published / name).read_bytes(), name
    assert pd.read_csv(folder / archive.STATUS)["measured"].all()
    # the analyses the run made, as `snakemake publish` archives them
    analyses = sorted(path.relative_to(published) for path in (published / archive.ANALYSES_FOLDER).rglob("*.csv"))
    assert analyses and analyses == sorted(
        p.relative_to(folder) for p in (folder / archive.ANALYSES_FOLDER).rglob("*.csv")
    )
    for path in analyses:
        assert (folder / path).read_bytes() == (published / path).read_bytes(), path
    archive.check_archive(folder)


def test_a_run_part_way_publishes_its_measured_cells_only(smoke_config, tmp_path):
    project, config = smoke_config
    root = tmp_path / "project"
    files = ResultFiles(config["name"])
    shutil.copytree(project / files.root, root / files.root)
    reports = f"{ReportFiles(config['name']).root}/{archive.ANALYSES_FOLDER}"  # the analyses the run made
    shutil.copytree(project / reports, root / reports)
    robustness = ReportFiles(config["name"]).robustness  # every policy's: left out while a cell is missing
    shutil.copyfile(project / robustness, root / robustness)
    variant, n_joints = grid.sac_cells(config)[-1]
    (root / files.evaluation(variant, n_joints, config["sac"]["seeds"][-1])).unlink()  # one seed of one cell
    kind, loss, latent_n, dim = grid.latent_groups(config)[0]
    (root / files.latent_run(kind, loss, latent_n, dim, config["latent"]["seeds"][0], "best.pt")).unlink()
    status = cell_status(config, root)
    missing = status[~status["measured"]]
    assert list(zip(missing["stage"], missing["row"], missing["n_joints"])) == [
        ("sac", variant, n_joints), ("latent", f"{kind}_{loss}", latent_n)
    ]  # fmt: skip
    assert missing["measured_seeds"].tolist() == [len(config["sac"]["seeds"]) - 1, len(config["latent"]["seeds"]) - 1]
    folder = publish_progress(config, tmp_path / "smoke", root=root)
    table = pd.read_csv(folder / "table_6_1.csv")
    assert (variant, n_joints) not in set(zip(table["variant"], table["n_joints"]))
    assert len(table) == len(grid.sac_cells(config)) - 1 + len(grid.solver_runs(config))
    selection = pd.read_csv(folder / "table_5_1.csv")
    assert len(selection) == len(grid.latent_groups(config)) - 1
    assert not (folder / "robustness.csv").exists()
    per_seed = pd.read_csv(folder / archive.PER_SEED)
    assert not ((per_seed["variant"] == variant) & (per_seed["n_joints"] == n_joints)).any()
    # the analyses of its policies, but not of the cell taken away
    archived = folder / archive.ANALYSES_FOLDER
    analyses = {path.relative_to(archived).as_posix() for path in archived.rglob("*.csv")}
    made = {path.relative_to(project / reports).as_posix() for path in (project / reports).rglob("*.csv")}
    assert analyses == {path for path in made if not path.endswith(f"/{variant}_N{n_joints}.csv")} != made
    archive.check_archive(folder)
    # every seed of each measured latent group, the group taken away left out
    latent = pd.read_csv(folder / archive.LATENT_RUNS)
    assert len(latent) == (len(grid.latent_groups(config)) - 1) * len(config["latent"]["seeds"])
    groups = [line for line in render.latent_runs(folder).splitlines()[2:] if line.startswith("| ")]
    assert len(groups) == len(grid.latent_groups(config)) - 1
    # the page's status block names what is not yet measured
    block = render.status(folder)
    assert f"| SAC | `{variant}` |" in block and f"of the config's {len(status)} cells measured" in block
    # a status table that does not match the archive's Table 6.1 is refused, naming the file
    marked = pd.read_csv(folder / archive.STATUS)
    marked["measured"] = True
    marked.to_csv(folder / archive.STATUS, index=False)
    with pytest.raises(ValueError, match=r"status.csv marks .* measured"):
        archive.check_archive(folder)


def test_the_command_publishes_and_refuses_a_run_with_nothing_measured_in_one_line(
    smoke_config, tmp_path, monkeypatch, capsys
):
    assert cli.main(["publish-progress", "--configfile", SMOKE, "--out", str(tmp_path / "out")]) == 0
    assert "the cells of smoke measured so far (sac " in capsys.readouterr().out
    archive.check_archive(tmp_path / "out")
    monkeypatch.chdir(copy_project(tmp_path / "bare"))  # the workflow's files, no results yet
    assert cli.main(["publish-progress", "--configfile", SMOKE, "--out", str(tmp_path / "empty")]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "no cell of config smoke's Table 6.1 is measured yet" in error
    assert not (tmp_path / "empty").exists()
