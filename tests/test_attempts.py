"""A training job's ledger of attempts (ikrl.attempts) and the times the archive reads with it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from ikrl import archive, attempts

BENCHMARK_HEADER = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"


def busy(seconds: float) -> None:
    end = time.process_time() + seconds
    while time.process_time() < end:
        pass


def write_benchmark(path, wall: float, cpu: float) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(BENCHMARK_HEADER + f"{wall}\t0:00:01\t300.5\t1\t1\t1\t0\t0\t50\t{cpu}\n")


def test_a_job_that_starts_over_carries_nothing_and_records_its_attempt(tmp_path):
    ledger = tmp_path / "job.attempts.json"
    ledger.write_text(
        json.dumps(
            {
                "format": attempts.FORMAT,
                "current": {"cpu_seconds": 9, "wall_seconds": 9},
                "earlier": {"attempts": 3, "cpu_seconds": 9, "wall_seconds": 9, "unrecorded": True},
            }
        )
    )
    with attempts.recorded(ledger, resumed=False) as carried:
        busy(0.2)
    assert carried == attempts.Cost()
    data = json.loads(ledger.read_text())
    assert data["earlier"] == {"attempts": 0, "cpu_seconds": 0.0, "wall_seconds": 0.0, "unrecorded": False}
    assert data["current"]["pid"] == os.getpid() and data["current"]["cpu_seconds"] >= 0.2
    assert data["current"]["wall_seconds"] >= data["current"]["cpu_seconds"] * 0.5


def test_a_resumed_job_adds_its_last_attempt_to_the_earlier_ones(tmp_path):
    ledger = tmp_path / "job.attempts.json"
    with attempts.recorded(ledger, resumed=False):
        busy(0.1)
    first = json.loads(ledger.read_text())["current"]
    with attempts.recorded(ledger, resumed=True) as carried:
        busy(0.1)
    assert carried.attempts == 1 and not carried.unrecorded
    assert carried.cpu_seconds == pytest.approx(first["cpu_seconds"])
    with attempts.recorded(ledger, resumed=True) as carried:
        pass
    assert carried.attempts == 2 and carried.cpu_seconds >= 0.2


def test_a_job_resumed_from_an_attempt_without_a_ledger_is_marked_unrecorded(tmp_path):
    ledger = tmp_path / "job.attempts.json"
    with attempts.recorded(ledger, resumed=True) as carried:
        pass
    assert carried == attempts.Cost(1, 0.0, 0.0, unrecorded=True)
    with attempts.recorded(ledger, resumed=True) as carried:  # the mark stays with the job's later attempts
        pass
    assert carried.attempts == 2 and carried.unrecorded


def test_a_killed_attempt_leaves_its_cost_up_to_the_last_rewrite(tmp_path):
    """SIGKILL: nothing runs at exit; the periodic rewrite has recorded all but the last interval."""
    ledger = tmp_path / "job.attempts.json"
    code = ("import time, sys\nfrom ikrl import attempts\n"
            "with attempts.recorded(sys.argv[1], resumed=False, interval=0.1):\n"
            "    while True: pass\n")  # fmt: skip
    proc = subprocess.Popen([sys.executable, "-c", code, str(ledger)])
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if ledger.exists() and json.loads(ledger.read_text())["current"]["cpu_seconds"] >= 0.5:
                break
            time.sleep(0.1)
        else:
            pytest.fail("the ledger never recorded half a CPU-second")
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    assert json.loads(ledger.read_text())["current"]["pid"] == proc.pid
    assert attempts.carried_cost(ledger, resumed=True).cpu_seconds >= 0.5


def test_job_times_count_every_recorded_attempt(tmp_path):
    benchmarks = tmp_path / "benchmarks"
    resumed = benchmarks / "train_sac" / "baseline_N2_seeds0-1.tsv"
    write_benchmark(resumed, wall=100.0, cpu=80.0)
    write_benchmark(benchmarks / "train_sac" / "baseline_N5_seeds0-1.tsv", wall=50.0, cpu=40.0)
    write_benchmark(benchmarks / "evaluate_policy" / "baseline_N2_seeds0-1.tsv", wall=5.0, cpu=4.0)
    attempts.ledger_path(resumed).write_text(json.dumps({
        "format": attempts.FORMAT, "current": {"pid": 1, "cpu_seconds": 80.0, "wall_seconds": 100.0},
        "earlier": {"attempts": 2, "cpu_seconds": 30.0, "wall_seconds": 60.0, "unrecorded": True}}))  # fmt: skip
    assert archive.read_benchmark(resumed) == {"s": 160.0, "cpu_time": 110.0, "max_rss": 300.5, "attempts": 3,
                                               "unrecorded": 1.0}  # fmt: skip
    times = archive.job_times(benchmarks).set_index("rule")
    assert times.loc["train_sac", "cpu_seconds"] == 150.0 and times.loc["train_sac", "wall_seconds"] == 210.0
    assert times.loc["train_sac", "max_wall_seconds"] == 160.0
    assert (times.loc["train_sac", "resumed_jobs"], times.loc["train_sac", "unrecorded_jobs"]) == (1, 1)
    assert (times.loc["evaluate_policy", "resumed_jobs"], times.loc["evaluate_policy", "unrecorded_jobs"]) == (0, 0)
    seeds = archive.training_times(benchmarks).set_index(["n_joints", "seed"])
    assert seeds.loc[(2, 1), "train_cpu_seconds"] == 110.0 and seeds.loc[(5, 0), "train_cpu_seconds"] == 40.0


def test_a_damaged_ledger_is_named(tmp_path):
    benchmark = tmp_path / "train_sac" / "baseline_N2_seeds0.tsv"
    write_benchmark(benchmark, wall=1.0, cpu=1.0)
    attempts.ledger_path(benchmark).write_text(json.dumps({"format": attempts.FORMAT, "earlier": {}}))
    with pytest.raises(ValueError, match=r"baseline_N2_seeds0\.attempts\.json"):
        archive.read_benchmark(benchmark)


def test_the_ledger_lies_beside_the_benchmark_the_rules_declare():
    from ikrl.cli import _attempts_ledger

    job = {"config_name": "thesis", "experiment": "e", "rule": "train_sac",
           "wildcards": {"variant": "baseline", "n_joints": "20", "seeds": "0-1"}}  # fmt: skip
    assert (
        str(_attempts_ledger(json.dumps(job)))
        == "results/thesis/benchmarks/train_sac/baseline_N20_seeds0-1.attempts.json"
    )
    job = {**job, "rule": "train_latent",
           "wildcards": {"kind": "vae", "loss": "distance", "n_joints": "5", "latent_dim": "4", "seeds": "0-1"}}  # fmt: skip
    assert (
        str(_attempts_ledger(json.dumps(job)))
        == "results/thesis/benchmarks/train_latent/vae_distance_N5_z4.attempts.json"
    )
    assert _attempts_ledger(json.dumps({**job, "rule": "evaluate_policy"})) is None and _attempts_ledger(None) is None
