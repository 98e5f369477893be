"""The timing scripts (``benchmarks/bench_*.py``) run on tiny sizes, in this process: each finishes, prints its
table and writes its JSON in the shape docs/benchmarks.md reads its numbers from. What they time is not checked
(a smoke run's seconds mean nothing); that they still run against the package, with every table filled, is.
"""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path

import pytest

PROJECT = Path(__file__).resolve().parents[1]
BENCHMARKS = PROJECT / "benchmarks"
# A SAC population a few updates long: a 20-transition warm-up, small networks and batches.
TINY_SAC = json.dumps({"start_buffer_size": 20, "batch_size": 8, "actor_hidden": [16], "critic_hidden": [16]})


def benchmark(name: str):
    """The script ``benchmarks/<name>.py`` as a module (its directory on the path: they share ``machine``)."""
    if str(BENCHMARKS) not in sys.path:
        sys.path.insert(0, str(BENCHMARKS))
    return importlib.import_module(name)


def written(path) -> dict:
    report = json.loads(path.read_text())
    assert report["machine"]["cpu_model"] and report["machine"]["ikrl"]
    return report


def test_bench_env_times_the_single_and_the_vector_env(tmp_path, capsys):
    out = tmp_path / "env.json"
    argv = ["--n-joints", "2", "3", "--num-envs", "4", "--single-steps", "20", "--vector-steps", "2", "--repeats", "1",
            "--out", str(out)]  # fmt: skip
    assert benchmark("bench_env").main(argv) == 0
    rows = written(out)["results"]
    assert [(r["env"], r["n_joints"], r["num_envs"]) for r in rows] == [
        ("single", 2, 1), ("vector", 2, 4), ("single", 3, 1), ("vector", 3, 4)
    ]  # fmt: skip
    assert all(r["env_steps_per_s"] > 0 and len(r["repeats_env_steps_per_s"]) == 1 for r in rows)
    assert len(capsys.readouterr().out.splitlines()) == 1 + len(rows) + 1  # header, a row each, where written


def test_bench_solvers_times_every_solver_at_every_n(tmp_path, capsys):
    out = tmp_path / "solvers.json"
    assert benchmark("bench_solvers").main(["--n-joints", "2", "3", "--batch", "4", "--repeats", "1",
                                            "--out", str(out)]) == 0  # fmt: skip
    cells = written(out)["results"]
    assert [(c["solver"], c["n_joints"]) for c in cells] == [(s, n) for s in ("ccd", "fabrik", "dls") for n in (2, 3)]
    assert all(c["solves_per_second"] > 0 and 0 <= c["solved_ratio"] <= 1 for c in cells)
    assert capsys.readouterr().out.splitlines()[0].split()[:3] == ["solver", "N", "median"]


def test_bench_latent_step_times_each_variant(capsys):
    argv = ["--n-joints", "2", "--latent-dim", "2", "--steps", "1", "--warmup", "0", "--batch-size", "16",
            "--variants", "eager", "fused"]  # fmt: skip
    assert benchmark("bench_latent_step").main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0].strip() for line in lines[:2]] == ["eager", "fused"]
    report = json.loads(lines[-1])
    assert list(report["results"]) == ["eager", "fused"] and report["machine"]["cpu_model"]
    assert all(r["ms_per_step"] > 0 for r in report["results"].values())


def test_bench_critic_features_times_both_critics_in_both_settings(tmp_path):
    out = tmp_path / "critic.json"
    small = json.dumps({"start_buffer_size": 20, "actor_hidden": [16], "critic_hidden": [16]})  # both batch sizes
    argv = ["--n-joints", "2", "--seeds", "2", "--updates", "2", "--repeats", "1", "--hyperparameters", small,
            "--out", str(out)]  # fmt: skip
    assert benchmark("bench_critic_features").main(argv) == 0
    rows = written(out)["rows"]
    assert [(r["n_joints"], r["setting"]) for r in rows] == [(2, "thesis"), (2, "default")]
    assert all(r["plain_updates_per_s"] > 0 and r["kinematic_updates_per_s"] > 0 and r["ratio"] > 0 for r in rows)


def test_bench_blas_threads_times_each_actor_with_blas_at_its_default_and_on_one_thread(tmp_path):
    out = tmp_path / "blas.json"
    argv = ["--seeds", "2", "--n-joints", "2", "--episodes", "1", "--repeats", "1", "--neighbours", "0",
            "--n-time-steps", "10", "--hyperparameters", TINY_SAC, "--out", str(out)]  # fmt: skip
    assert benchmark("bench_blas_threads").main(argv) == 0
    rows = written(out)["rows"]
    assert [(r["actor"], r["neighbours"]) for r in rows] == [("latent", 0), ("gaussian", 0)]
    assert all(r["default_s_per_episode"] > 0 and r["one_s_per_episode"] > 0 for r in rows)


def test_bench_blas_threads_busy_neighbour_stops_when_told():
    """The neighbour a measurement runs beside (``--neighbours``): it works until its event is set, then ends."""
    import multiprocessing

    stop = multiprocessing.Event()
    neighbour = multiprocessing.Process(target=benchmark("bench_blas_threads").busy, args=(stop,), daemon=True)
    neighbour.start()
    neighbour.join(0.05)
    assert neighbour.is_alive()  # busy until told
    stop.set()
    neighbour.join(10)
    assert neighbour.exitcode == 0


def test_bench_myopic_update_times_the_full_update_and_the_shortcut(tmp_path):
    out = tmp_path / "myopic.json"
    argv = ["--n-joints", "2", "--seeds", "2", "--steps", "8", "--repeats", "1", "--hyperparameters", TINY_SAC,
            "--out", str(out)]  # fmt: skip
    assert benchmark("bench_myopic_update").main(argv) == 0
    rows = written(out)["rows"]
    assert [(r["n_joints"], r["actor"]) for r in rows] == [(2, "plain"), (2, "latent")]
    assert all(r["full_s"] > 0 and r["skip_s"] > 0 for r in rows)


def test_bench_myopic_update_refuses_a_critic_that_is_not_myopic(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit:
        benchmark("bench_myopic_update").main(["--hyperparameters", '{"gamma": 0.5}', "--out", str(tmp_path / "x")])
    assert exit.value.code == 2 and "gamma 0.5" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_bench_population_update_gives_the_same_statistics_run_to_run(tmp_path):
    out = tmp_path / "update.json"
    argv = ["--n-joints", "2", "--seeds", "2", "--updates", "2", "--warmup", "1", "--repeats", "2", "--variants",
            "eager", "--hyperparameters", TINY_SAC, "--out", str(out)]  # fmt: skip
    assert benchmark("bench_population_update").main(argv) == 0
    (row,) = written(out)["rows"]
    assert row["variant"] == "eager" and row["ms_per_update"] > 0 and len(row["ms_repeats"]) == 2
    assert row["same_run_to_run"]  # from the same state and batches, the eager update is deterministic


def test_bench_latent_times_every_column_and_checks_bfloat16s_quality(tmp_path):
    out = tmp_path / "latent.json"
    argv = ["--n-joints", "2", "--epochs", "1", "--repeats", "1", "--quality-epochs", "1", "--kinds", "supervised",
            "--train", "64", "--val", "16", "--test", "16", "--batch-size", "32", "--population", "2",
            "--out", str(out)]  # fmt: skip
    assert benchmark("bench_latent").main(argv) == 0
    report = written(out)
    (row,) = report["timing"]
    columns = [f"{p}_{c}" for p in ("float32", "bfloat16") for c in ("single", "S1", "S2", "S2seq")]
    assert all(row[f"{c}_s_per_epoch_per_seed"] == row[f"{c}_s_per_epoch_per_seed"] for c in columns)  # not NaN
    assert row["float32_single_speedup_vs_single_float32"] == 1.0
    assert [(q["kind"], q["precision"], len(q["best_val_loss"])) for q in report["quality"]] == [
        ("supervised", "float32", 3), ("supervised", "bfloat16", 3)
    ]  # fmt: skip


def test_bench_sac_fills_the_throughput_thesis_and_population_tables(tmp_path, capsys):
    out = tmp_path / "sac.json"
    argv = ["--no-sb3", "--n-joints", "2", "--repeats", "1", "--steps", "5", "--thesis-episodes", "1", "--warmup", "20",
            "--n-time-steps", "10", "--population", "--population-n-joints", "2", "--population-episodes", "1",
            "--population-steps", "5", "--population-seeds", "1", "2", "--out", str(out)]  # fmt: skip
    assert benchmark("bench_sac").main(argv) == 0
    report = written(out)
    (throughput,) = report["throughput"]
    assert throughput["ikrl_updates_per_s"] > 0 and "sb3_env_steps_per_s" not in throughput
    (thesis,) = report["thesis_config"]
    assert thesis["episodes"] == 1 and thesis["env_steps"] <= 10
    rows = report["population"]
    assert [(r["n_joints"], r["schedule"]) for r in rows] == [(2, "episode"), (2, "step")]
    assert all(r[f"population_S{s}_vs_single"] > 0 for r in rows for s in (1, 2))
    assert "population_S10_vs_single" not in rows[0]
