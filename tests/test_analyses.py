"""The research analyses (``analyses/*.py``) run on tiny sizes, in this process: each finishes and prints or
writes what its docstring says, in the shape it says (docs/findings.md and the results pages render their outputs
at full size from the results archives). The two that read a training run's outputs get a tiny gamma-0 run of two
seeds, trained here in well under a second; the last test runs the commands their workflow rules plan (``snakemake -n -p``).
"""

from __future__ import annotations

import importlib
import re
import shlex
import shutil
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml
from workflow_run import PROJECT, copy_project, snakemake

from ikrl import paths
from ikrl.sac.population import train_population
from ikrl.variants import sac_config

ANALYSES = PROJECT / "analyses"
N_JOINTS, SEEDS = 2, (0, 1)


def analysis(name: str):
    """The script ``analyses/<name>.py`` as a module (its directory on the path: they share ``far_targets``)."""
    if str(ANALYSES) not in sys.path:
        sys.path.insert(0, str(ANALYSES))
    return importlib.import_module(name)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """``results/<config>/sac/baseline_gamma0`` of a tiny run: N = 2, seeds 0 and 1, a few updates each."""
    root = tmp_path_factory.mktemp("run") / "sac" / "baseline_gamma0"
    tiny = {"n_episodes": 2, "start_buffer_size": 10, "batch_size": 8, "actor_hidden": [16], "critic_hidden": [16]}
    checkpoints = [root / f"N{N_JOINTS}_seed{seed}" / "policy.pt" for seed in SEEDS]
    train_population(sac_config("baseline_gamma0", tiny), N_JOINTS, list(SEEDS), env_kwargs={"n_time_steps": 20},
                     checkpoints=checkpoints, progress=False)  # fmt: skip
    return root


RUN = ["--n-joints", str(N_JOINTS), "--seeds", *map(str, SEEDS), "--grid-size", "3"]


def test_arm_extension_prints_a_line_per_seed_and_writes_their_rows(run_dir, tmp_path, capsys):
    out = tmp_path / "arm.csv"
    assert analysis("arm_extension").main([str(run_dir), *RUN, "--n-time-steps", "20", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in lines] == ["seed 0", "seed 1", "mean of 2 seeds"]
    rows = pd.read_csv(out)
    assert rows["seed"].tolist() == list(SEEDS)
    assert {"solved", "closest", "radial_shortfall", "off_angle_deg", "r_after_5", "r_after_20"} <= set(rows)
    assert "r_after_50" not in rows  # the trace stops at the episode's end
    assert rows["n_time_steps"].tolist() == [20, 20]
    assert rows["far_targets"].tolist() == [3, 3]  # the 3 x 3 grid's outer ring (radius 5/6 of the reach)
    assert rows["solved"].between(0, 1).all() and (rows["closest"] > 0).all()


def test_myopic_gap_prints_each_number_per_seed_and_writes_their_rows(run_dir, tmp_path, capsys):
    out = tmp_path / "gap.csv"
    argv = [str(run_dir), *RUN, "--steps", "2", "--starts", "2", "--iterations", "3", "--out", str(out)]
    assert analysis("myopic_gap").main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = pd.read_csv(out)
    assert rows["seed"].tolist() == list(SEEDS)
    assert [line.split()[0] for line in lines] == list(rows.columns[1:-3])  # the numbers; then the settings
    assert all(re.fullmatch(r"\S+ +mean +-?[\d.]+ +per seed -?[\d.]+ -?[\d.]+", line) for line in lines), lines
    assert (rows["states"] >= 3).all()  # at least the first step's 3 far targets
    assert rows[["steps", "starts", "iterations"]].drop_duplicates().values.tolist() == [[2, 2, 3]]
    assert rows["critic_prefers_optimum"].between(0, 1).all()


def test_the_far_target_analyses_name_a_missing_policy(run_dir, capsys):
    for name in ("arm_extension", "myopic_gap"):
        with pytest.raises(SystemExit) as exit:
            analysis(name).main([str(run_dir), "--n-joints", str(N_JOINTS), "--seeds", "7"])
        assert exit.value.code == 2
        assert f"no policy at {run_dir / 'N2_seed7' / 'policy.pt'}" in capsys.readouterr().err.splitlines()[-1]


def test_the_far_target_analyses_refuse_a_policy_of_another_arm(tmp_path, capsys):
    """Their arithmetic models unit segments and joint-angle increments: a policy trained on half-length segments is
    refused in one line naming the setting, not measured on the wrong arm."""
    root = tmp_path / "sac" / "baseline_gamma0"
    tiny = {"n_episodes": 1, "start_buffer_size": 10, "batch_size": 8, "actor_hidden": [8], "critic_hidden": [8]}
    train_population(sac_config("baseline_gamma0", tiny), N_JOINTS, [0], progress=False,
                     env_kwargs={"n_time_steps": 20, "segment_length": 0.5},
                     checkpoints=[root / f"N{N_JOINTS}_seed0" / "policy.pt"])  # fmt: skip
    for name in ("arm_extension", "myopic_gap"):
        with pytest.raises(SystemExit) as exit:
            analysis(name).main([str(root), "--n-joints", str(N_JOINTS), "--seeds", "0"])
        assert exit.value.code == 2
        assert "was trained on an arm with {'segment_length': 0.5}" in capsys.readouterr().err.splitlines()[-1]


def test_myopic_optimum_solves_a_short_arm_and_writes_its_numbers(tmp_path, capsys):
    out = tmp_path / "N2.csv"
    argv = ["--n-joints", "2", "--grid-size", "5", "--n-time-steps", "3", "--starts", "2", "--iterations", "30",
            "--out", str(out)]  # fmt: skip
    assert analysis("myopic_optimum").main(argv) == 0
    assert capsys.readouterr().out.startswith("N = 2: solved ")
    (row,) = pd.read_csv(out).to_dict("records")
    assert row["seed"] == 0 and (row["grid_size"], row["n_time_steps"], row["starts"], row["iterations"]) == (
        5,
        3,
        2,
        30,
    )
    assert row["solved"] > 0.5  # one step of at most 1 rad a joint reaches most of a 2-joint arm's grid
    assert all(0 <= row[f"solved_q{k}"] <= 1 for k in range(1, 5)) and row["mean_steps"] <= row["max_steps"] <= 3
    with pytest.raises(SystemExit):  # a file holds one N's numbers
        analysis("myopic_optimum").main(["--n-joints", "2", "5", "--out", str(out)])
    assert "--out writes one N's row" in capsys.readouterr().err


def test_perfect_critic_trains_and_evaluates_each_seed(tmp_path, capsys):
    out = tmp_path / "N2.csv"
    argv = ["--n-joints", "2", "--seeds", "0", "1", "--updates", "3", "--arms", "4", "--batch-size", "4",
            "--actor-hidden", "8", "--grid-size", "5", "--n-time-steps", "5", "--out", str(out)]  # fmt: skip
    assert analysis("perfect_critic").main(argv) == 0
    assert [line.split(":")[0] for line in capsys.readouterr().out.splitlines()] == ["N = 2 seed 0", "N = 2 seed 1"]
    rows = pd.read_csv(out)
    assert (
        rows["seed"].tolist() == [0, 1]
        and (rows["updates"] == 3).all()
        and (rows["actor_hidden"].astype(str) == "8").all()
    )
    assert rows[["solved", "solved_q1", "solved_q4", "training_success"]].apply(lambda c: c.between(0, 1)).all().all()


def test_the_analysis_rules_run_the_scripts_on_a_configs_policies(run_dir, tmp_path, monkeypatch, capsys):
    """Every script of analyses/ is an on-demand rule: ``snakemake analyses`` plans one job per script and
    (variant, N), reading the run's policies where training left them; each planned command, run here (myopic_gap's argmax cut short), writes its rows into the config's
    reports."""
    project = copy_project(tmp_path / "project")
    config = yaml.safe_load((project / "config/smoke.yaml").read_text())
    config["name"] = "tiny"
    config["sac"].update(variants=["baseline_gamma0"], n_joints=[N_JOINTS], seeds=list(SEEDS))
    config["sac"]["hyperparameters"].update(schedule="episode", train_iterations=2)  # perfect_critic: 8 updates
    (project / "config/tiny.yaml").write_text(yaml.safe_dump(config))
    shutil.copytree(run_dir, project / "results/tiny/sac/baseline_gamma0")  # as train_sac leaves them
    dry = snakemake(project, "-n", "-p", "analyses", "--configfile", "config/tiny.yaml")
    assert dry.returncode == 0, dry.stderr[-3000:]
    commands = [line.split("Shell command: ", 1)[1] for line in dry.stdout.splitlines() if "python analyses/" in line]
    scripts = sorted(paths.ANALYSES)
    # every script of analyses/ is a rule's (far_targets.py is what two of them share)
    assert sorted(path.stem for path in ANALYSES.glob("*.py") if path.stem != "far_targets") == scripts
    assert sorted(shlex.split(c)[1] for c in commands) == [f"analyses/{name}.py" for name in scripts]
    # the policies are where train_sac leaves them: the four analyses are all that runs
    stats = dry.stdout.split("Job stats:", 1)[1].split("total", 1)[0]
    assert sorted(re.findall(r"^(\w+) +\d+$", stats, flags=re.M)) == sorted([*scripts, "analyses"])
    (critic,) = [c for c in commands if "perfect_critic" in c]  # the config's actor and budget: 4 episodes x 2
    assert "--updates 8 --batch-size" in critic and f"--seeds {' '.join(map(str, SEEDS))}" in critic
    monkeypatch.chdir(project)
    shorter = {"myopic_gap": ["--steps", "2", "--starts", "2", "--iterations", "3"],  # its argmax at full size: s
               "myopic_optimum": ["--starts", "2", "--iterations", "3"]}  # fmt: skip
    for command in commands:
        argv = shlex.split(command.split(" > ", 1)[0])  # the job's own stdout goes to its log
        name = Path(argv[1]).stem
        assert analysis(name).main(argv[2:] + shorter.get(name, [])) == 0
    for name in ("arm_extension", "myopic_gap"):
        rows = pd.read_csv(project / f"reports/tiny/analyses/{name}/baseline_gamma0_N{N_JOINTS}.csv")
        assert rows["seed"].tolist() == list(SEEDS)
    assert pd.read_csv(project / f"reports/tiny/analyses/perfect_critic/N{N_JOINTS}.csv")["seed"].tolist() == list(
        SEEDS
    )
    assert pd.read_csv(project / f"reports/tiny/analyses/myopic_optimum/N{N_JOINTS}.csv")["seed"].tolist() == [0]
