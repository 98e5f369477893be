"""ikrl.grid: the SAC runs and latent-model groups a config asks for."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from ikrl import grid
from ikrl.variants import POLICY_VARIANTS

ROOT = Path(__file__).resolve().parents[1]


def test_sac_runs_follow_n_joints_by_variant():
    config = {
        "sac": {
            "variants": ["baseline", "latent_2"],
            "n_joints": [2, 5],
            "n_joints_by_variant": {"baseline": [2, 5, 10]},
            "seeds": [0, 1],
        }
    }
    assert grid.sac_n_joints(config, "baseline") == [2, 5, 10]
    assert grid.sac_n_joints(config, "latent_2") == [2, 5]
    runs = grid.sac_runs(config)
    assert len(runs) == (3 + 2) * 2 and len(set(runs)) == len(runs)
    assert runs[:2] == [("baseline", 2, 0), ("baseline", 2, 1)]
    assert ("latent_2", 10, 0) not in runs and ("baseline", 10, 1) in runs
    del config["sac"]["n_joints_by_variant"]  # optional: the schema's default is {}
    assert grid.sac_n_joints(config, "baseline") == [2, 5]


def test_latent_groups_give_supervised_models_latent_dim_0():
    config = {
        "latent": {
            "experiments": [
                {"kind": "vae", "loss": "distance", "n_joints": [2, 5], "latent_dims": [2, 8]},
                {"kind": "supervised", "loss": "imitation", "n_joints": [5]},
            ]
        }
    }
    assert grid.latent_groups(config) == [
        ("vae", "distance", 2, 2), ("vae", "distance", 2, 8), ("vae", "distance", 5, 2), ("vae", "distance", 5, 8),
        ("supervised", "imitation", 5, 0),
    ]  # fmt: skip


def test_thesis_grid_sizes():
    """docs/thesis.md §6: 7 variants, VAE variants to N = 15, supervised to 10, baseline to 20; 10 seeds."""
    config = yaml.safe_load((ROOT / "config/thesis.yaml").read_text())
    runs = grid.sac_runs(config)
    by_variant = {v: sorted({n for w, n, _ in runs if w == v}) for v in config["sac"]["variants"]}
    assert by_variant["baseline"][-1] == 20 and by_variant["latent_4"][-1] == 15
    assert by_variant["super_distance"][-1] == 10
    assert len(runs) == 10 * sum(len(ns) for ns in by_variant.values())


def test_analysis_cells_are_every_sac_cell_and_the_myopic_ones_on_the_arm_they_model():
    """arm_extension for every SAC cell, myopic_gap for the gamma-0 ones; none on an arm of other segments or a
    grid without an outer ring (the far-target diagnoses model unit segments)."""
    config = yaml.safe_load((ROOT / "config/config.yaml").read_text())
    cells = grid.analysis_cells(config)
    assert [(v, n) for a, v, n in cells if a == "arm_extension"] == grid.sac_cells(config)
    assert [(v, n) for a, v, n in cells if a == "myopic_gap"] == grid.myopic_cells(config) != []
    assert grid.analysis_cells({**config, "env": {**config["env"], "segment_length": 0.5}}) == []
    assert grid.analysis_cells({**config, "evaluation": {"grid_size": 1}}) == []


def test_the_perfect_critic_trains_the_configs_actor_with_its_budget_on_alg_1s_schedule_only():
    thesis = yaml.safe_load((ROOT / "config/thesis.yaml").read_text())
    assert grid.perfect_critic_settings(thesis, 20) == {"updates": 100_000, "batch_size": 32, "lr": 5e-4,
                                                        "actor_hidden": [128, 128], "seeds": list(range(10))}  # fmt: skip
    assert grid.perfect_critic_settings(yaml.safe_load((ROOT / "config/config.yaml").read_text()), 10) is None
    # the task's analyses at each N of a gamma-0 cell: the myopic optimum everywhere, the perfect critic on Alg. 1's
    gamma0 = {**thesis, "sac": {**thesis["sac"], "variants": ["baseline", "baseline_gamma0"], "n_joints": [5, 10],
                                 "n_joints_by_variant": {"baseline_gamma0": [10]}}}  # fmt: skip
    task = [(name, n) for name, variant, n in grid.analysis_cells(gamma0) if variant is None]
    assert task == [("myopic_optimum", 10), ("perfect_critic", 10)]


def test_sac_seed_groups_split_seeds_per_job_in_order():
    config = {"sac": {"variants": ["baseline"], "n_joints": [2, 5], "seeds": [4, 0, 1, 2, 3]}}
    assert grid.sac_seed_groups(config) == [[4, 0, 1, 2, 3]]  # default: all seeds in one job
    config["sac"]["seeds_per_job"] = 2
    assert grid.sac_seed_groups(config) == [[4, 0], [1, 2], [3]]
    jobs = grid.sac_jobs(config)
    assert jobs[:3] == [("baseline", 2, (4, 0)), ("baseline", 2, (1, 2)), ("baseline", 2, (3,))] and len(jobs) == 6
    assert sorted(s for _, n, seeds in jobs if n == 5 for s in seeds) == [0, 1, 2, 3, 4]
    assert grid.seeds_tag((4, 0)) == "4-0"


def _sac_config(**sac):
    base = {"variants": ["baseline"], "n_joints": [2, 5], "seeds": [0], "hyperparameters": {"n_episodes": 10}}
    return {"sac": {**base, **sac}, "latent": {"experiments": []}, "solvers": {"variants": [], "n_joints": []}}


def test_sac_hyperparameters_of_an_n_override_the_common_ones():
    config = _sac_config(by_n_joints={"5": {"n_episodes": 50, "gamma": 0.9}})  # YAML may give str keys
    assert grid.sac_hyperparameters(config, 2) == {"n_episodes": 10}
    assert grid.sac_hyperparameters(config, "5") == {"n_episodes": 50, "gamma": 0.9}


def test_solvers_are_evaluated_once_per_n_with_seed_0():
    config = {"solvers": {"variants": ["ccd", "dls"], "n_joints": [2, 3]}}
    assert grid.solver_runs(config) == [("ccd", 2, 0), ("ccd", 3, 0), ("dls", 2, 0), ("dls", 3, 0)]


def test_check_config_names_the_key_and_the_n():
    grid.check_config(_sac_config())
    with pytest.raises(ValueError, match=r"sac.hyperparameters \(N = 5\)"):
        grid.check_config(_sac_config(by_n_joints={5: {"no_such_field": 1}}))
    with pytest.raises(ValueError, match=r"sac.n_joints_by_variant names variants not in sac.variants"):
        grid.check_config(_sac_config(n_joints_by_variant={"latent_4": [2]}))
    with pytest.raises(ValueError, match="latent_4 at N = 2 acts through the vae model"):
        grid.check_config(_sac_config(variants=["latent_4"]))
    latent = _sac_config()
    latent["latent"] = {"experiments": [{"kind": "vae", "loss": "distance", "n_joints": [2], "latent_dims": [4]}],
                        "hyperparameters": {"vae": {"num_epochs": "many"}}}  # fmt: skip
    with pytest.raises(ValueError, match=r"latent.hyperparameters.vae \(vae, distance, N = 2\)"):
        grid.check_config(latent)


# Every config file in config/: a base config, or an overlay and the base it goes on (its header says so).
BASE_CONFIGS = ("config", "smoke", "thesis")
OVERLAYS = {
    "default_her": "config",
    "default_10seeds": "config",
    "default_raw": "config",
    "thesis_ablations": "thesis",
    "thesis_her": "thesis",
    "thesis_n5": "thesis",
    "thesis_n20": "thesis",
    "thesis_n20_batch256": "thesis",
    "thesis_n20_critic256": "thesis",
    "thesis_n20_critic256_batch256": "thesis",
    "thesis_n20_learned": "thesis",
    "thesis_model_free": "thesis",
    "thesis_latent_relative": "thesis",
    "thesis_kinematic": "thesis",
    "thesis_rehearsal": "thesis",
    "thesis_sound_agent": "thesis",
    "thesis_sound_agent_n20": "thesis",
    "thesis_sound_agent_kinematic": "thesis",
}


def test_every_config_file_is_a_base_or_a_known_overlay():
    names = {path.stem for path in (ROOT / "config").glob("*.yaml")}
    assert names == set(BASE_CONFIGS) | set(OVERLAYS), "add a new config file to BASE_CONFIGS or OVERLAYS"
    for overlay, base in OVERLAYS.items():
        first_line = (ROOT / f"config/{overlay}.yaml").read_text().splitlines()[0]
        assert first_line.startswith(f"# Overlay on config/{base}.yaml"), first_line


@pytest.mark.parametrize("name", [*BASE_CONFIGS, *OVERLAYS])
def test_every_config_passes_the_checks_the_workflow_runs_before_any_job(name, tmp_path, monkeypatch):
    """What `snakemake --configfile BASE OVERLAY` checks first: the merged config against the schema, then
    ``grid.check_config``; and an overlay writes to results of its own (its own name). A config that reuses
    another's latent models (latent.selection_from) is refused until that config's Table 5.1 exists, except
    for its variants that need none."""
    from snakemake.utils import update_config, validate

    config = yaml.safe_load((ROOT / f"config/{OVERLAYS.get(name, name)}.yaml").read_text())
    if name in OVERLAYS:
        overlay = yaml.safe_load((ROOT / f"config/{name}.yaml").read_text())
        assert overlay["name"] == name and overlay["name"] != config["name"]
        update_config(config, overlay)
    validate(config, str(ROOT / "workflow/schemas/config.schema.yaml"))
    if sources := grid.selection_sources(config):
        monkeypatch.chdir(tmp_path)  # a fresh project: no other config's results
        with pytest.raises(ValueError, match=f"its Table 5.1 reports/{sources[0]}/table_5_1.csv does not exist"):
            grid.check_config(config)
        config["sac"]["variants"] = [v for v in config["sac"]["variants"] if not POLICY_VARIANTS[v].uses_latent_model]
        by_variant = grid.n_joints_by_variant(config)
        config["sac"]["n_joints_by_variant"] = {v: by_variant[v] for v in config["sac"]["variants"] if v in by_variant}
    grid.check_config(config)
    assert grid.sac_runs(config)


# ------------------------------------------------- latent.selection_from: another config's latent models


@pytest.fixture(scope="module")
def reused_project(tmp_path_factory):
    """A project holding config "thesis"'s Table 5.1 for latent_2 at N = 2, its checkpoint a tiny VAE of the
    segment-length-1 arm; a second table whose checkpoint is of an arm of segment length 2; and config "more"'s
    table for latent_4 at N = 2 (the segment-length-1 arm)."""
    import json

    import pandas as pd

    from ikrl.cli import main

    project = tmp_path_factory.mktemp("reused")
    for name, length, dim in (("thesis", "1.0", 2), ("long_arm", "2.0", 2), ("more", "1.0", 4)):
        latent = project / f"results/{name}/latent/vae_distance/N2_z{dim}_seed0"
        assert main(["make-dataset", "--n-joints", "2", "--seed", "0", "--train", "64", "--val", "32", "--test", "16",
                     "--segment-length", length, "--out", str(project / f"{name}.npz")]) == 0  # fmt: skip
        assert main(["train-latent", "--kind", "vae", "--n-joints", "2", "--latent-dim", str(dim), "--loss", "distance",
                     "--seed", "0", "--dataset", str(project / f"{name}.npz"), "--hyperparameters",
                     json.dumps({"num_epochs": 2, "batch_size": 32, "val_interval": 1}),
                     "--history", str(latent / "history.csv"), "--out", str(latent / "best.pt")]) == 0  # fmt: skip
        (project / f"reports/{name}").mkdir(parents=True)
        pd.DataFrame([{"kind": "vae", "loss": "distance", "n_joints": 2, "latent_dim": dim,
                       "checkpoint": str((latent / "best.pt").relative_to(project))}]).to_csv(
            project / f"reports/{name}/table_5_1.csv", index=False)  # fmt: skip
    return project


def _reusing(selection_from: str | list[str], variants=("baseline", "latent_2")) -> dict:
    """The smoke config as "reuser": latent_2 at N = 2 on another config's selection, no latent models of its own."""
    from snakemake.utils import validate

    config = yaml.safe_load((ROOT / "config/smoke.yaml").read_text())
    config["name"] = "reuser"
    config["sac"].update(variants=list(variants), n_joints=[2])
    config["latent"] = {"seeds": [0], "experiments": [], "selection_from": selection_from}
    validate(config, str(ROOT / "workflow/schemas/config.schema.yaml"))
    return config


def test_a_reused_selection_is_that_configs_table_and_is_checked_before_any_job(reused_project, monkeypatch):
    monkeypatch.chdir(reused_project)
    config = _reusing("thesis")
    grid.check_config(config)  # the table, its row and its checkpoint (kind, N, latent dim, arm) all fit
    assert grid.latent_selection_table(config, "latent_2", 2) == "reports/thesis/table_5_1.csv"
    del config["latent"]["selection_from"]
    assert grid.latent_selection_table(config, "latent_2", 2) == "reports/reuser/table_5_1.csv"  # its own


def test_a_list_of_reused_selections_takes_each_model_from_the_first_table_that_has_it(reused_project, monkeypatch):
    """latent_2 is in "thesis"'s table only, latent_4 in "more"'s only: each job's input is the table that has it."""
    monkeypatch.chdir(reused_project)
    config = _reusing(["thesis", "more"], variants=("baseline", "latent_2", "latent_4"))
    grid.check_config(config)
    assert grid.selection_tables(config) == ["reports/thesis/table_5_1.csv", "reports/more/table_5_1.csv"]
    assert grid.latent_selection_table(config, "latent_2", 2) == "reports/thesis/table_5_1.csv"
    assert grid.latent_selection_table(config, "latent_4", 2) == "reports/more/table_5_1.csv"
    with pytest.raises(
        ValueError, match=r"^config key latent.selection_from: \['thesis'\]: latent_4 at N = 2: .*no row"
    ):
        grid.check_config(_reusing(["thesis"], variants=("baseline", "latent_2", "latent_4")))


@pytest.mark.parametrize(
    ("selection_from", "change", "named"),
    [
        ("nothing_here", {}, "'nothing_here': its Table 5.1 reports/nothing_here/table_5_1.csv does not exist"),
        ("long_arm", {}, "but the SAC arm has segment length 1.0"),  # a decoder of the arm of segment length 2
        ("thesis", {"n_joints": [2, 5]}, "'thesis': latent_2 at N = 5: reports/thesis/table_5_1.csv has no row"),
        ("reuser", {}, "'reuser' names this config's own name"),
        (["thesis", "reuser"], {}, "['thesis', 'reuser'] names this config's own name"),
        (["thesis", "thesis"], {}, "names a config twice"),
        (["thesis", "nothing_here"], {}, "its Table 5.1 reports/nothing_here/table_5_1.csv does not exist"),
    ],
)
def test_a_reused_selection_that_does_not_fit_is_refused_naming_the_key(reused_project, monkeypatch, selection_from,
                                                                       change, named):  # fmt: skip
    monkeypatch.chdir(reused_project)
    config = _reusing(selection_from)
    config["sac"].update(change)
    with pytest.raises(ValueError, match=r"^config key latent.selection_from: ") as refused:
        grid.check_config(config)
    assert named in str(refused.value)


def test_a_reused_selection_with_latent_experiments_of_its_own_is_refused(reused_project, monkeypatch):
    monkeypatch.chdir(reused_project)
    config = _reusing("thesis")
    config["latent"]["experiments"] = [{"kind": "vae", "loss": "distance", "n_joints": [2], "latent_dims": [2]}]
    with pytest.raises(ValueError, match="reuses those configs' latent models, so this config trains none"):
        grid.check_config(config)


def test_without_latent_variants_a_missing_reused_selection_is_no_error(tmp_path, monkeypatch):
    """The config's plain variants can run before the other config has its Table 5.1."""
    monkeypatch.chdir(tmp_path)
    grid.check_config(_reusing("thesis", variants=("baseline", "baseline_her_gamma0")))


def test_a_run_read_before_its_reused_models_exist_checks_only_the_names(reused_project, monkeypatch):
    """``reused_models=False`` (``ikrl publish-progress``: a run whose latent rows wait for another config's Table
    5.1): the models are not looked for, the names still are."""
    monkeypatch.chdir(reused_project)
    grid.check_config(_reusing("nothing_here"), reused_models=False)
    grid.check_config(_reusing("long_arm"), reused_models=False)
    with pytest.raises(ValueError, match="names this config's own name"):
        grid.check_config(_reusing("reuser"), reused_models=False)
