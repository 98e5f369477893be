"""ikrl.figure_catalogue and ikrl.figure_specs: which figures a config asks for, what each one plots
(as a spec: data, not a command line), and how a spec is checked and drawn."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import yaml

from ikrl import figure_catalogue as catalogue
from ikrl import figure_specs

ROOT = Path(__file__).resolve().parents[1]


def _config(name: str) -> dict:
    """A workflow config with the schema's defaults filled in, as the rules see it."""
    from snakemake.utils import validate

    config = yaml.safe_load((ROOT / f"config/{name}.yaml").read_text())
    validate(config, str(ROOT / "workflow/schemas/config.schema.yaml"))
    return config


@pytest.fixture(scope="module")
def smoke() -> dict:
    return _config("smoke")


@pytest.mark.parametrize("name", ["smoke", "config", "thesis"])
def test_every_figure_has_a_valid_spec_and_its_own_path(name):
    config = _config(name)
    paths = catalogue.all_figures(config)
    assert len(paths) == len(set(paths)) and all(p.startswith(f"reports/{config['name']}/figures/") for p in paths)
    for family in catalogue.families(config):
        for figure in catalogue.figures_of(family):
            figure_specs.check_spec(figure.spec)
            assert figure.report["caption"].startswith("../report/") and figure.labels["figure"]


def test_policy_panels_aggregate_every_seed_and_show_the_first_seeds_episode(smoke):
    panels = catalogue.policy_panels(smoke)
    cells = [(v, n) for v in smoke["sac"]["variants"] for n in smoke["sac"]["n_joints"]]
    assert all(len(figures) == len(cells) for figures in panels.values())
    maps = {f.path: f.spec for f in panels["min_distance"]}
    spec = maps["reports/smoke/figures/fig_6_3_min_distance_latent_4_N2.png"]
    assert spec["evaluations"] == [f"results/smoke/evaluation/latent_4/N2_seed{s}.csv" for s in smoke["sac"]["seeds"]]
    inference = panels["inference"][0].spec
    assert inference["trajectory"] == "results/smoke/trajectories/baseline/N2_seed0.csv"
    assert inference["title"] == "SAC baseline, N = 2 (seed 0)"
    assert panels["steps"][0].report["subcategory"] == "Grid maps: baseline"


def test_comparisons_and_fig_5_13_only_for_variants_the_config_runs(smoke):
    config = copy.deepcopy(smoke)
    config["sac"]["variants"] = ["baseline", "latent_4", "super_distance"]
    config["sac"]["n_joints_by_variant"] = {"latent_4": [2, 5]}
    comparisons = {f.path: f.spec for f in catalogue.training(config)["comparisons"]}
    assert sorted(comparisons) == [
        "reports/smoke/figures/fig_5_14_sac_super_distance.png",
        "reports/smoke/figures/fig_5_9_sac_vae.png",
    ]
    vae = comparisons["reports/smoke/figures/fig_5_9_sac_vae.png"]["panels"]
    # a column per N the compared variants train, the baseline beside them where it trains too
    assert list(vae) == ["N = 2", "N = 5"]
    assert list(vae["N = 2"]) == ["baseline", "latent 4"] and list(vae["N = 5"]) == ["latent 4"]
    latent = catalogue.angles(config)["latent"]
    assert [f.path for f in latent] == ["reports/smoke/figures/fig_5_13_angles_N2.png"]  # N = 5: one variant only
    assert list(latent[0].spec["groups"]) == ["baseline", "latent 4"]


def test_a_families_inputs_are_the_files_its_specs_read_each_once(smoke):
    panels = catalogue.policy_panels(smoke)
    files = catalogue.input_files(panels)
    seeds, cells = smoke["sac"]["seeds"], len(smoke["sac"]["variants"])
    assert len(files) == len(set(files)) == cells * (2 * len(seeds) + 1)  # evaluations, histories, a trajectory
    assert catalogue.input_files(catalogue.classical(smoke)) == [
        "results/smoke/solvers/ccd/runtime.csv", "results/smoke/solvers/ccd/N3_grid.csv"
    ]  # fmt: skip


def test_solver_maps_of_the_wildcard_are_patterns(smoke):
    family = catalogue.solver_maps(smoke, "{solver}")
    assert [f.path for f in family["min_distance"]] == ["reports/smoke/figures/fig_6_3_min_distance_{solver}_N3.png"]
    assert family["steps"][0].spec["evaluations"] == ["results/smoke/evaluation/{solver}/N3_seed0.csv"]


def test_training_curves_follow_the_configs_budget(smoke):
    assert catalogue.training_x(smoke) == "episode"
    config = copy.deepcopy(smoke)
    config["sac"]["by_n_joints"] = {2: {"max_env_steps": 1000}}
    assert {f.spec["x"] for f in catalogue.training(config)["curves"]} == {"env_steps"}


def test_stages_the_config_skips_have_no_figures(smoke):
    config = copy.deepcopy(smoke)
    config["latent"]["experiments"] = []
    config["sac"]["variants"] = []
    config["solvers"]["variants"] = ["fabrik"]
    paths = catalogue.all_figures(config)
    assert not any("fig_4_4" in p or "fig_5_" in p or "fig_6_1" in p or "fig_6_2" in p for p in paths)
    assert catalogue.report_tables(config) == []


def test_input_files_walk_lists_and_groups():
    spec = {
        "kind": "training-comparison",
        "out": "c.png",
        "panels": {"N = 2": {"a": ["x.csv", "y.csv"], "b": ["z.csv"]}},
    }
    assert list(figure_specs.input_files(spec)) == [("panels", "x.csv"), ("panels", "y.csv"), ("panels", "z.csv")]
    assert list(figure_specs.input_files({"kind": "uniform-ee", "out": "u.png"})) == []


def test_panels_come_in_the_order_of_n_through_the_json_specs():
    """The default config's relabelling comparison draws N = 2, 5, 10 left to right: the spec JSON that
    a figure job gets keeps the catalogue's order (sorted keys put "N = 10" before "N = 2")."""
    import json

    config = _config("config")
    figures = [f for f in catalogue.figures_of(catalogue.training(config)) if "relabelling" in f.path]
    assert len(figures) == 2  # the training curves and (the config has a learning curve) the solved ratio
    for spec in json.loads(figure_specs.dumps([figure.spec for figure in figures])):
        assert list(spec["panels"]) == ["N = 2", "N = 5", "N = 10"]
        assert list(spec["panels"]["N = 10"]) == ["baseline", "baseline + HER"]


def test_solved_ratio_curves_come_with_a_learning_curve_and_read_the_comparisons_histories(smoke):
    from ikrl import grid

    config = copy.deepcopy(smoke)
    config["sac"]["variants"] = ["baseline", "baseline_her"]
    config["sac"]["learning_curve"] = None
    assert catalogue.training(config)["solved_curves"] == [] and grid.learning_curve(config) is None
    config["sac"]["learning_curve"] = {"every": 500}
    assert grid.learning_curve(config) == {
        "every": 500, "grid_size": config["evaluation"]["grid_size"], "n_time_steps": config["env"]["n_time_steps"]
    }  # fmt: skip
    (figure,) = catalogue.training(config)["solved_curves"]
    assert figure.path == "reports/smoke/figures/fig_sac_relabelling_solved_ratio.png"
    assert figure.spec["kind"] == "solved-ratio-curves"
    comparison = next(f for f in catalogue.training(config)["comparisons"] if "relabelling" in f.path)
    assert figure.spec["panels"] == comparison.spec["panels"]
    size = config["evaluation"]["grid_size"]
    assert f"on the {size} x {size} grid, evaluated every 500 env steps" in figure.spec["title"]
    figure_specs.check_spec(figure.spec)


def test_a_family_s_spec_file_is_named_by_its_content(smoke, tmp_path, monkeypatch):
    """The rules pass specs as a file (a command line over 128 KiB cannot start): the same specs give the same
    file, written once; other specs another file; the file holds exactly the family's specs."""
    import json

    monkeypatch.chdir(tmp_path)
    family = catalogue.policy_panels(smoke)
    path = catalogue.spec_file(family, "policy_panels", smoke)
    assert path.startswith(".snakemake/ikrl-figure-specs/smoke/policy_panels-") and path.endswith(".json")
    assert json.loads(Path(path).read_text()) == json.loads(catalogue.specs(family))
    written = Path(path).stat().st_mtime_ns
    assert catalogue.spec_file(catalogue.policy_panels(copy.deepcopy(smoke)), "policy_panels", smoke) == path
    assert Path(path).stat().st_mtime_ns == written
    other = copy.deepcopy(smoke)
    other["sac"]["seeds"] = [0]
    assert catalogue.spec_file(catalogue.policy_panels(other), "policy_panels", other) != path


# ------------------------------------------------------ `ikrl figure KIND`: every registered kind

# A value for each field a figure's flags give, as flags: files need not exist to be parsed.
_FLAGS = {
    "grid": ["--grid", "g.csv"],
    "evaluations": ["--evaluations", "e0.csv", "e1.csv"],
    "runtime": ["--runtime", "r.csv"],
    "histories": ["--histories", "h.csv"],
    "trajectory": ["--trajectory", "t.csv"],
    "table": ["--table", "table_6_1.csv"],
    "n_joints": ["--n-joints", "2"],
    "groups": ["--group", "N = 2=h0.csv,h1.csv"],
    "panels": ["--group", "N = 2::baseline=h0.csv,h1.csv"],
}


@pytest.mark.parametrize("kind", list(figure_specs.KINDS))
def test_ikrl_figure_takes_every_registered_kind(kind):
    """The registry is the CLI's list of figures: each kind parses, and its flags give a valid spec of it."""
    from ikrl import cli

    flags = [flag for field in figure_specs.KINDS[kind].fields for flag in _FLAGS.get(field, [])]
    args = cli.build_parser().parse_args(["figure", kind, *flags, "--out", "f.png"])
    spec = cli._figure_spec_from_flags(args)
    figure_specs.check_spec(spec)
    assert spec["kind"] == kind and spec["out"] == "f.png"
    assert all(spec.get(field) is not None for field in figure_specs.KINDS[kind].inputs)


def test_ikrl_figure_draws_the_kinds_that_need_no_results(tmp_path):
    """Drawn end to end by `ikrl figure KIND`: the kinds computed from scratch, and the learning curve."""
    import matplotlib.image
    import pandas as pd

    from ikrl import cli

    history = tmp_path / "h.csv"
    pd.DataFrame({"variant": "baseline", "n_joints": 2, "seed": 0, "episode": [1, 2, 3], "env_steps": [100, 200, 300],
                  "grid_solved_ratio": [0.0, None, 0.5]}).to_csv(history, index=False)  # fmt: skip
    commands = {
        "ccd-trajectory": ["--n-joints", "2"],
        "uniform-ee": ["--n-joints-list", "2", "3"],
        "ccd-angle-pairs": [],
        "solved-ratio-curves": ["--group", f"N = 2::baseline={history}"],
    }
    for kind, flags in commands.items():
        out = tmp_path / f"{kind}.png"
        assert cli.main(["figure", kind, *flags, "--out", str(out)]) == 0, kind
        assert matplotlib.image.imread(out).ndim == 3, kind
