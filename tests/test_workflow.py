"""End to end: the smoke config through Snakemake, tracked by a real MLflow server.

The workflow is copied into a temporary project, run with 8 parallel jobs on this machine's cores
(``conftest.py``), and checked as a user would: the table, a second run that does nothing, exactly
one FINISHED MLflow run per job against a server and against the default SQLite store (many
writers at once, none lost, none duplicated, no "database is locked"), an invalid config that fails
before any job, and a failing job that leaves a FAILED run and no output that looks complete.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pandas as pd
import pytest
import torch
import yaml
from mlflow import MlflowClient
from workflow_run import (
    SMOKE,
    TABLE,
    check_one_finished_run_per_job,
    copy_project,
    job_runs,
    seed_runs,
    snakemake,
    workflow_env,
)

from ikrl import grid
from ikrl.tables import TABLE_6_1_COLUMNS
from ikrl.validation import check_workflow_config
from ikrl.variants import POLICY_VARIANTS

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow


def test_table_has_every_solver_row(smoke_run):
    project, _ = smoke_run
    table = pd.read_csv(project / TABLE)
    assert tuple(table.columns) == TABLE_6_1_COLUMNS
    trained = yaml.safe_load((project / "config/smoke.yaml").read_text())["sac"]["variants"]
    expected = {(solver, 3) for solver in ("ccd", "fabrik", "dls")} | {(variant, 2) for variant in trained}
    assert set(zip(table["variant"], table["n_joints"])) == expected
    assert (table["config"] == "smoke").all()
    # 100 steps of at most 1 rad per joint are plenty for CCD on N <= 3.
    assert (table.loc[table["variant"] == "ccd", "solved_ratio_mean"] >= 0.95).all()
    solvers = table[table["variant"].isin(["ccd", "fabrik", "dls"])]
    assert solvers[["thesis_solved_ratio", "thesis_min_distance"]].isna().all().all()  # no solver rows in the thesis
    policies = table[table["variant"].isin(list(POLICY_VARIANTS))].set_index("variant")
    assert (policies["n_seeds"] == 2).all()
    assert (policies.loc["baseline", "thesis_solved_ratio"], policies.loc["baseline", "thesis_min_distance"]) == (
        0.73,
        0.09,
    )
    assert policies.loc["super_imitation", "thesis_solved_ratio"] == 0.19
    table_5_1 = pd.read_csv(project / "reports/smoke/table_5_1.csv")
    assert table_5_1[["kind", "loss", "n_joints"]].values.tolist() == [
        ["supervised", "imitation", 2],
        ["vae", "distance", 2],
    ]
    assert table_5_1["latent_dim"].tolist()[1:] == [4] and table_5_1["latent_dim"].iloc[:1].isna().all()
    for row in table_5_1.itertuples():  # the selected checkpoint is the seed with the lowest validation loss
        run_dir = (project / row.checkpoint).parent
        prefix = run_dir.name.rsplit("_seed", 1)[0]
        val_losses = [
            torch.load(run_dir.parent / f"{prefix}_seed{seed}" / "best.pt", weights_only=True)["metadata"]["val_loss"]
            for seed in (0, 1)
        ]
        assert row.val_loss == pytest.approx(min(val_losses))
    table_5_2 = pd.read_csv(project / "reports/smoke/table_5_2.csv")
    assert sorted(table_5_2[["variant", "n_joints", "n_seeds"]].values.tolist()) == sorted(
        [variant, 2, 2] for variant in trained
    )
    for figure in (
        "fig_4_6_ccd_runtime.png", "fig_3_11_ccd_trajectory_N3.png", "fig_6_1_ccd_sweeps_N3.png",
        "fig_5_6_training_baseline.png", "fig_5_7_inference_baseline_N2.png", "fig_6_4_steps_baseline_N2.png",
        "fig_6_2_angles_N2.png", "fig_9_1_alpha_loss_baseline_N2.png", "fig_4_4_uniform_end_effectors.png",
        "fig_4_5_ccd_angle_pairs.png", "fig_5_latent_vae_distance.png", "fig_5_latent_supervised_imitation.png",
        "fig_5_9_sac_vae.png", "fig_5_13_angles_N2.png", "fig_5_15_sac_super_imitation.png",
        "fig_summary_solved_ratio.png", "fig_6_3_min_distance_latent_4_N2.png", "fig_6_4_steps_super_imitation_N2.png", "fig_6_3_min_distance_ccd_N3.png",
        "fig_5_9_sac_vae_solved_ratio.png",
    ):  # fmt: skip
        assert (project / "reports/smoke/figures" / figure).stat().st_size > 10_000, figure
    # the config's learning curve: grid evaluations in the training histories
    history = pd.read_csv(project / "results/smoke/sac/latent_4/N2_seed1/history.csv")
    assert history["grid_solved_ratio"].notna().sum() >= 2 and history["grid_solved_ratio"].dropna().between(0, 1).all()


def test_the_smoke_run_draws_every_figure_of_every_registered_kind(smoke_run):
    """Every figure the smoke config asks for is drawn (by the workflow's `ikrl figure batch` and Table 6.1's job),
    and between them they are of every kind of the figure registry (ikrl.figure_specs.KINDS): each kind drawn end
    to end from a run's results at least once."""
    from snakemake.utils import validate

    from ikrl import figure_catalogue, figure_specs

    project, _ = smoke_run
    config = yaml.safe_load((project / SMOKE).read_text())
    validate(config, str(project / "workflow/schemas/config.schema.yaml"))
    figures = [figure for family in figure_catalogue.families(config) for figure in figure_catalogue.figures_of(family)]
    kinds = {figure.spec["kind"] for figure in figures} | {"solved-ratio"}  # the summary figure, Table 6.1's job's
    assert kinds == set(figure_specs.KINDS)
    paths = [*figure_catalogue.all_figures(config), figure_catalogue.summary_figure(config)]
    small = [path for path in paths if (project / path).stat().st_size < 10_000]
    assert small == []


def test_one_finished_mlflow_run_per_job(smoke_run, server):
    project, result = smoke_run
    client = MlflowClient(server)
    runs = check_one_finished_run_per_job(client, project, result)
    assert len({run.info.run_name for run in runs}) == len(runs)  # run name = rule + wildcards
    # every seed of a population job has its own run (for training and for evaluation)
    settings = yaml.safe_load((project / SMOKE).read_text())
    by_rule = Counter(run.data.tags["snakemake.rule"] for run in seed_runs(client))
    latent_runs = len(grid.latent_groups(settings)) * len(settings["latent"]["seeds"])
    assert by_rule == {"train_sac": len(grid.sac_runs(settings)), "evaluate_policy": len(grid.sac_runs(settings)),
                       "train_latent": latent_runs}  # fmt: skip
    evaluation = next(
        run
        for run in runs
        if run.data.tags["snakemake.rule"] == "evaluate_solver"
        and run.data.tags["wildcard.solver"] == "ccd"
        and run.data.tags["wildcard.n_joints"] == "3"
    )
    assert evaluation.data.tags["config"] == "smoke"
    assert evaluation.data.params["grid_size"] == "5" and evaluation.data.params["n_time_steps"] == "100"
    assert evaluation.data.metrics["solved_ratio"] >= 0.95
    artifacts = [item.path for item in client.list_artifacts(evaluation.info.run_id)]
    assert artifacts == ["N3_seed0.csv"]


def test_parallel_jobs_on_sqlite_store_lose_no_run(sqlite_smoke_run):
    """8 jobs at once on 2 cores, all writing to the project's mlflow.db: one FINISHED run each."""
    project, result = sqlite_smoke_run
    client = MlflowClient(f"sqlite:///{project / 'mlflow.db'}")
    runs = check_one_finished_run_per_job(client, project, result)
    # The default store keeps artifacts in the project, next to the database.
    assert all(run.info.artifact_uri.startswith((project / "mlartifacts").as_uri()) for run in runs)


def test_second_run_does_nothing(smoke_run, server):
    project, _ = smoke_run
    before = len(job_runs(MlflowClient(server)))
    again = snakemake(project, "--cores", "2", TABLE, "--configfile", SMOKE, tracking_uri=server)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "Nothing to be done" in again.stdout + again.stderr
    assert len(job_runs(MlflowClient(server))) == before


SMOKE_TABLE = "reports/smoke/table_6_1.csv"  # the smoke config's own Table 6.1 (TABLE: the last config's copy)


def test_a_second_config_leaves_the_first_configs_reports(smoke_run, tmp_path):
    """Each config's tables and figures under reports/<config name>/: running another config after the smoke one
    leaves the smoke reports as they were; the main target is the table of the config asked for."""
    project = tmp_path / "project"
    shutil.copytree(smoke_run[0], project, symlinks=True)
    smoke_reports = {path: path.read_bytes() for path in (project / "reports/smoke").rglob("*") if path.is_file()}
    assert (project / TABLE).read_bytes() == (project / SMOKE_TABLE).read_bytes()
    settings = yaml.safe_load((project / SMOKE).read_text())
    settings |= {"name": "smoke_solvers", "sac": {**settings["sac"], "variants": []},
                 "latent": {**settings["latent"], "experiments": []},
                 "solvers": {**settings["solvers"], "variants": ["fabrik"]},
                 "ccd_runtime": {**settings["ccd_runtime"], "n_joints": [2]}}  # fmt: skip
    (project / "config/smoke_solvers.yaml").write_text(yaml.safe_dump(settings))
    second = snakemake(project, "--cores", "2", TABLE, "--configfile", "config/smoke_solvers.yaml")
    assert second.returncode == 0, second.stderr[-3000:]
    assert {
        path: path.read_bytes() for path in (project / "reports/smoke").rglob("*") if path.is_file()
    } == smoke_reports
    own = pd.read_csv(project / "reports/smoke_solvers/table_6_1.csv")
    assert set(own["variant"]) == {"fabrik"} and set(own["config"]) == {"smoke_solvers"}
    assert (project / TABLE).read_bytes() == (project / "reports/smoke_solvers/table_6_1.csv").read_bytes()
    assert (project / "reports/smoke_solvers/figures/fig_summary_solved_ratio.png").is_file()
    # the main target under the first config again: its own table, copied back, nothing else rebuilt
    again = snakemake(project, "--cores", "2", TABLE, "--configfile", SMOKE)
    assert again.returncode == 0, again.stderr[-3000:]
    assert (project / TABLE).read_bytes() == smoke_reports[project / SMOKE_TABLE]
    assert re.findall(r"^(?:local)?rule (\w+):$", again.stdout + again.stderr, flags=re.M) == ["latest_table_6_1"]


def test_failing_job_leaves_failed_run_and_no_output(smoke_run, server, tmp_path):
    project = tmp_path / "project"
    shutil.copytree(smoke_run[0], project, symlinks=True)
    # A garbled input: the jobs that read it (its Fig. 6.3 and the table) must fail, naming it.
    broken = project / "results/smoke/evaluation/dls/N3_seed0.csv"
    broken.write_text("variant,n_joints\nnot a table")
    figure = project / "reports/smoke/figures/fig_6_3_min_distance_dls_N3.png"
    failed = snakemake(project, "--cores", "1", TABLE, "--configfile", SMOKE, tracking_uri=server)
    assert failed.returncode != 0
    runs = [run for run in job_runs(MlflowClient(server)) if run.info.status == "FAILED"]
    assert [run.data.tags["snakemake.rule"] for run in runs] in (["figure_solver_maps"], ["table_6_1"])
    assert "N3_seed0.csv" in runs[0].data.tags["error"]
    # The failed job left nothing a rerun would take as complete: its output is gone,
    # no temporary file is left behind, and a dry run still schedules it.
    output = figure if runs[0].data.tags["snakemake.rule"] == "figure_solver_maps" else project / SMOKE_TABLE
    assert not output.exists()
    assert not list(project.rglob("*.partial*"))
    dry = snakemake(project, "-n", TABLE, "--configfile", SMOKE)
    assert runs[0].data.tags["snakemake.rule"] in dry.stdout


@pytest.mark.parametrize(
    ("patch", "named"),
    [
        ({"evaluation": {"grid_size": 5, "gird": 3}}, "gird"),
        ({"evaluation": {"grid_size": "five"}}, "grid_size"),
        ({"solvers": {"variants": ["ccd", "newton"]}}, "newton"),
        ({"sac": {"variants": ["actor_critic"], "n_joints": [2], "seeds": [0]}}, "actor_critic"),
        # latent_4 needs a VAE of latent dim 4 at N = 2, which this latent grid does not train
        (
            {"latent": {"seeds": [0], "experiments": [{"kind": "vae", "loss": "distance", "n_joints": [2], "latent_dims": [2]}]},
             "sac": {"variants": ["latent_4"], "n_joints": [2], "seeds": [0]}},
            "sac.variants: latent_4 at N = 2",
        ),
        # keys that select nothing
        ({"sac": {"variants": ["baseline"], "n_joints": [2], "seeds": [0], "by_n_joints": {7: {"gamma": 0.5}}}},
         "sac.by_n_joints overrides N = [7], which no variant in sac.variants trains"),
        ({"sac": {"variants": ["baseline"], "n_joints": [], "seeds": [0]}}, "sac.n_joints is empty"),
        ({"latent": {"seeds": [0], "experiments": [{"kind": "vae", "loss": "distance", "n_joints": [2], "latent_dims": [2]}],
                     "hyperparameters": {"supervised": {"num_epoch": 3}}},
          "sac": {"variants": ["baseline"], "n_joints": [2], "seeds": [0]}},
         "latent.hyperparameters.supervised (no experiment uses it yet)"),
        ({"solvers": {"variants": ["ccd"], "n_joints": []}}, "solvers.n_joints is empty"),
        ({"latent": {"seeds": [0], "experiments": [], "batching": "parallel"}}, "latent.batching: 'parallel'"),
        # a value of the wrong type, named by its dotted key
        ({"env": {"segment_length": "one"}}, "config key env.segment_length: 'one' is not of type 'number'"),
        ({"sac": {"seeds": 3}}, "config key sac.seeds: 3 is not of type 'array'"),
        ({"evaluation": {"grid_size": [5]}}, "config key evaluation.grid_size: [5] is not of type 'integer'"),
        ({"latent": {"experiments": {"kind": "vae"}}}, "config key latent.experiments: {'kind': 'vae'} is not of type 'array'"),
        # a by_n_joints key that is no N (it failed as "invalid literal for int()")
        ({"sac": {"variants": ["baseline"], "n_joints": [2], "seeds": [0], "by_n_joints": {"two": {"gamma": 0.5}}}},
         "config key sac.by_n_joints.two: 'two' is not an N"),
        # a VAE experiment without latent sizes (it was blamed on latent.hyperparameters.vae)
        ({"latent": {"seeds": [0], "experiments": [{"kind": "supervised", "loss": "distance", "n_joints": [2]},
                                                   {"kind": "vae", "loss": "distance", "n_joints": [2]}]},
          "sac": {"variants": ["baseline"], "n_joints": [2], "seeds": [0]}},
         "config key latent.experiments[1].latent_dims is missing"),
    ],
)  # fmt: skip
def test_invalid_config_is_refused_naming_its_key(patch, named):
    """What the Snakefile runs first (ikrl.validation.check_workflow_config), in process: one line naming the
    key. The next test runs two of these cases through Snakemake: that the workflow stops there, before any job."""
    config = yaml.safe_load((ROOT / SMOKE).read_text())
    config.update(patch)
    with pytest.raises(ValueError) as refused:
        check_workflow_config(config, ROOT / "workflow/schemas/config.schema.yaml")
    message = str(refused.value)
    assert named in message and "\n" not in message


@pytest.mark.parametrize(
    ("patch", "named"),
    [
        ({"evaluation": {"grid_size": "five"}}, "config key evaluation.grid_size: 'five' is not of type 'integer'"),
        # latent_4 needs a VAE of latent dim 4 at N = 2, which this latent grid does not train (ikrl.grid)
        (
            {"latent": {"seeds": [0], "experiments": [{"kind": "vae", "loss": "distance", "n_joints": [2], "latent_dims": [2]}]},
             "sac": {"variants": ["latent_4"], "n_joints": [2], "seeds": [0]}},
            "sac.variants: latent_4 at N = 2",
        ),
    ],
)  # fmt: skip
def test_invalid_config_fails_before_any_job(tmp_path, patch, named):
    """A schema refusal and one of ikrl.grid.check_config's, through the workflow: exit 2, one line, no job."""
    project = copy_project(tmp_path / "project")
    config = yaml.safe_load((project / "config/smoke.yaml").read_text())
    config.update(patch)
    (project / "config/bad.yaml").write_text(yaml.safe_dump(config))
    result = snakemake(project, "--cores", "2", TABLE, "--configfile", "config/bad.yaml")
    assert result.returncode == 2, result.stdout + result.stderr
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("config error: ") and named in last, result.stderr  # one line, naming the key
    assert "Traceback" not in result.stderr
    assert not (project / "results").exists() and not (project / "mlflow.db").exists()


def test_a_yaml_syntax_error_names_the_file_and_line(tmp_path):
    """The default config.yaml broken: the Snakefile names file and line; a broken --configfile fails inside
    Snakemake before the Snakefile runs, and `ikrl check-config` (what `make report` runs first) names it."""
    project = copy_project(tmp_path / "project")
    text = (project / "config/config.yaml").read_text().replace("variants: [", "variants: [[", 1)
    (project / "config/config.yaml").write_text(text)
    result = snakemake(project, "-n", TABLE)
    assert result.returncode == 2
    assert re.search(
        r"config error: config file config/config.yaml, line \d+, column \d+: YAML syntax error", result.stderr
    )
    checked = subprocess.run([sys.executable, "-m", "ikrl", "check-config", "config/config.yaml"], cwd=project,
                             capture_output=True, text=True)  # fmt: skip
    assert checked.returncode == 2 and re.search(r"config/config.yaml, line \d+", checked.stderr)


@pytest.mark.parametrize("config", ["config/config.yaml", "config/smoke.yaml", "config/thesis.yaml"])
def test_dry_run_of_every_config(tmp_path, config):
    project = copy_project(tmp_path / "project")
    result = snakemake(project, "-n", TABLE, "analyses", "--configfile", config)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "table_6_1" in result.stdout
    # the DAG trains what ikrl.grid says the config asks for (the benchmarks count on it)
    settings = yaml.safe_load((project / config).read_text())
    stats = result.stdout.split("Job stats:", 1)[1].split("total", 1)[0]
    counts = {m[0]: int(m[1]) for m in re.findall(r"^(\w+)\s+(\d+)$", stats, flags=re.M)}
    # one population job per (variant, N): all seeds of the cell in one train_sac job
    assert counts["train_sac"] == counts["evaluate_policy"] == len(grid.sac_jobs(settings))
    assert len(grid.sac_jobs(settings)) * len(settings["sac"]["seeds"]) == len(grid.sac_runs(settings))
    # one population job per latent group: all latent.seeds in one train_latent job
    assert counts["train_latent"] == len(grid.latent_groups(settings))
    # the on-demand analyses (rule `analyses`, asked for beside the table): one job per (variant, N) and script
    assert counts["arm_extension"] == len(grid.sac_cells(settings))
    assert counts.get("myopic_gap", 0) == len(grid.myopic_cells(settings))
    task = [(name, n) for name, variant, n in grid.analysis_cells(settings) if variant is None]  # one job per N each
    assert counts.get("myopic_optimum", 0) == len({n for _, n in grid.myopic_cells(settings)})
    assert counts.get("perfect_critic", 0) == len([n for name, n in task if name == "perfect_critic"])


def test_each_reused_latent_model_comes_from_the_first_listed_table_that_has_it(tmp_path):
    """latent.selection_from: [thesis, more]: latent_2 at N = 2 is in "thesis"'s Table 5.1 only, latent_4 in
    "more"'s only; each train_sac job gets the table that selected its model as input and flag."""
    import json

    from ikrl.cli import main

    project = copy_project(tmp_path / "project")
    for name, dim in (("thesis", 2), ("more", 4)):
        latent = f"results/{name}/latent/vae_distance/N2_z{dim}_seed0"
        assert main(["make-dataset", "--n-joints", "2", "--seed", "0", "--train", "64", "--val", "32", "--test", "16",
                     "--out", str(project / f"{name}.npz")]) == 0  # fmt: skip
        assert main(["train-latent", "--kind", "vae", "--n-joints", "2", "--latent-dim", str(dim), "--loss",
                     "distance", "--seed", "0", "--dataset", str(project / f"{name}.npz"), "--hyperparameters",
                     json.dumps({"num_epochs": 2, "batch_size": 32, "val_interval": 1}),
                     "--history", str(project / latent / "history.csv"),
                     "--out", str(project / latent / "best.pt")]) == 0  # fmt: skip
        (project / f"reports/{name}").mkdir(parents=True)
        pd.DataFrame([{"kind": "vae", "loss": "distance", "n_joints": 2, "latent_dim": dim,
                       "checkpoint": f"{latent}/best.pt"}]).to_csv(project / f"reports/{name}/table_5_1.csv",
                                                                   index=False)  # fmt: skip
    (project / "config/reuser.yaml").write_text(yaml.safe_dump({
        "name": "reuser", "sac": {"variants": ["latent_2", "latent_4"], "n_joints": [2], "n_joints_by_variant": None},
        "latent": {"experiments": [], "selection_from": ["thesis", "more"]}}))  # fmt: skip
    outputs = [f"results/reuser/sac/{variant}/N2_seed0/policy.pt" for variant in ("latent_2", "latent_4")]
    result = snakemake(project, "-n", "-p", *outputs, "--configfile", SMOKE, "config/reuser.yaml")
    assert result.returncode == 0, result.stderr[-3000:]
    commands = {v: line for line in result.stdout.splitlines() for v in ("latent_2", "latent_4")
                if f"ikrl train-sac --variant {v} " in line}  # fmt: skip
    assert "--latent-table reports/thesis/table_5_1.csv" in commands["latent_2"]
    assert "--latent-table reports/more/table_5_1.csv" in commands["latent_4"]


def test_seeds_per_job_splits_the_populations(tmp_path):
    """sac.seeds_per_job = 2 of 3 seeds: two train_sac jobs per (variant, N), seeds [0, 1] and [2]."""
    project = copy_project(tmp_path / "project")
    settings = yaml.safe_load((project / "config/config.yaml").read_text())
    settings["sac"]["seeds_per_job"] = 2
    (project / "config/split.yaml").write_text(yaml.safe_dump(settings))
    result = snakemake(project, "-n", "-p", TABLE, "--configfile", "config/split.yaml")
    assert result.returncode == 0, result.stderr[-3000:]
    stats = result.stdout.split("Job stats:", 1)[1].split("total", 1)[0]
    counts = {m[0]: int(m[1]) for m in re.findall(r"^(\w+)\s+(\d+)$", stats, flags=re.M)}
    cells = len(grid.sac_jobs({**settings, "sac": {**settings["sac"], "seeds_per_job": None}}))
    assert counts["train_sac"] == counts["train_sac_2"] == counts["evaluate_policy_2"] == cells
    assert "--seeds 0 1 " in result.stdout and "--seeds 2 " in result.stdout
    assert grid.sac_seed_groups(settings) == [[0, 1], [2]]


@pytest.mark.parametrize(
    "section, key, value",
    [("sac", "seeds_per_job", 0), ("sac", "seeds_per_job", -1), ("sac", "seeds_per_job", "two"),
     ("sac", "seeds", []), ("sac", "seeds", [0, 0]), ("latent", "seeds", [1, 1])],
)  # fmt: skip
def test_a_bad_population_fails_before_any_job(tmp_path, section, key, value):
    """No seed, a repeated seed or seeds_per_job < 1: refused by the schema, naming the key, before any job."""
    project = copy_project(tmp_path / "project")
    settings = yaml.safe_load((project / "config/smoke.yaml").read_text())
    settings[section][key] = value
    (project / "config/bad.yaml").write_text(yaml.safe_dump(settings))
    result = snakemake(project, "-n", TABLE, "--configfile", "config/bad.yaml")
    assert result.returncode != 0
    assert key in result.stdout + result.stderr
    assert not (project / "results").exists()


def test_the_workflow_lint_finds_a_lint_under_each_config(tmp_path):
    """`make test` lints the workflow under every committed config in one process (tests/lint_workflow.py),
    before the suite; here that check finds a lint, also in a config linted after the first."""
    project = copy_project(tmp_path / "project")
    for path in (project / "config").glob("*.yaml"):
        if path.name not in ("config.yaml", "smoke.yaml", "default_her.yaml"):
            path.unlink()
    with open(project / "workflow/rules/analyses.smk", "a") as rules:
        rules.write('\n\nrule unlogged:\n    output:\n        "unlogged.txt"\n    shell:\n        "touch {output}"\n')
    result = subprocess.run([sys.executable, str(ROOT / "tests/lint_workflow.py")], cwd=project,
                            env=workflow_env(), capture_output=True, text=True)  # fmt: skip
    assert result.returncode == 1, result.stdout + result.stderr
    lines = [line for line in result.stdout.splitlines() if line.startswith("snakemake --lint")]
    assert lines == [
        "snakemake --lint --configfile config/config.yaml: LINTS",
        "snakemake --lint --configfile config/config.yaml config/default_her.yaml: LINTS",
        "snakemake --lint --configfile config/smoke.yaml: LINTS",
    ], result.stdout
    assert result.stderr.count("Lints for rule unlogged") == 3


def test_spawned_jobs_see_the_same_config(tmp_path):
    """A remote executor's job re-reads the workflow with --configfiles but without the profile's
    replace-workflow-config; it must still plan exactly the commands the main process planned."""
    project = copy_project(tmp_path / "project")
    main = snakemake(project, "-n", "-p", TABLE, "--configfile", SMOKE)
    spawned = snakemake(project, "-n", "-p", TABLE, "--workflow-profile", "none", "--configfiles", SMOKE)
    assert main.returncode == 0 and spawned.returncode == 0, main.stderr[-2000:] + spawned.stderr[-2000:]

    def commands(result):
        return sorted(
            line for line in result.stdout.splitlines() if line.startswith("ikrl ") or "Shell command:" in line
        )

    assert commands(main) and commands(main) == commands(spawned)
