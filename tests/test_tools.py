"""The operations tools: ``ikrl job-times`` (a run's per-rule job times), and the scripts of ``tools/`` run on tiny
inputs in this process: ``learning_margins.py`` (reads the dispatch settings and the learning tests' JUnit XML),
``thesis_estimate.py`` (times a job kind at a tiny size), ``screen_sac_setting.py`` (screens two settings of a
tiny population) and ``suite_timeline.py`` (records a test and sums a timeline)."""

from __future__ import annotations

import importlib
import io
import json
import sys
from pathlib import Path

import pandas as pd
import pytest

from ikrl.cli import main

PROJECT = Path(__file__).resolve().parents[1]
TOOLS = PROJECT / "tools"
BENCHMARK_HEADER = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"


def tool(name: str):
    """The script ``tools/<name>.py`` as a module."""
    if str(TOOLS) not in sys.path:
        sys.path.insert(0, str(TOOLS))
    return importlib.import_module(name)


def benchmarks(root):
    """A run's benchmark folder: two train_sac populations (one without a memory reading) and a table job."""
    for path, seconds, rss, cpu in (("train_sac/baseline_N2_seeds0-1.tsv", 10.0, "300.4", 9.5),
                                    ("train_sac/baseline_N5_seeds0-1.tsv", 30.0, "NA", 28.0),
                                    ("table_6_1.tsv", 2.0, "120.0", 1.5)):  # fmt: skip
        (root / path).parent.mkdir(parents=True, exist_ok=True)
        (root / path).write_text(BENCHMARK_HEADER + f"{seconds}\t0:00:10\t{rss}\t1\t1\t1\t0\t0\t50\t{cpu}\n")
    return root


def test_job_times_prints_each_rules_jobs_as_markdown_or_csv(tmp_path, capsys):
    folder = benchmarks(tmp_path / "benchmarks")
    assert main(["job-times", str(folder)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[2:5] == ["| table_6_1 | 1 | 2.0 | 2.0 | 2 | 120 |", "| train_sac | 2 | 20.0 | 30.0 | 38 | 300 |",
                          "| **all** | 3 | | | 39 | |"]  # fmt: skip
    assert lines[-1] == "3 jobs, 42 job-seconds, 39 CPU-seconds in total."
    assert main(["job-times", str(folder), "--csv"]) == 0
    table = pd.read_csv(io.StringIO(capsys.readouterr().out))
    assert table.set_index("rule").loc["train_sac", ["jobs", "wall_seconds", "cpu_seconds", "max_rss_mb"]].tolist() == [
        2, 40.0, 37.5, 300.4
    ]  # fmt: skip


def test_learning_margins_reads_every_dispatch_setting_plain_first():
    settings = tool("learning_margins").dispatch_settings()
    lines = [
        line.split("#", 1)[0].split() for line in (PROJECT / "tests/dispatch_settings.txt").read_text().splitlines()
    ]
    assert settings[0] == {} and len(settings) == 1 + sum(1 for words in lines if words)
    assert all(settings[1:]) and all("=" not in key for s in settings for key in s)


def test_learning_margins_reads_outcomes_and_recorded_values_from_junit_xml(tmp_path):
    xml = tmp_path / "junit.xml"
    xml.write_text("""<?xml version="1.0" encoding="utf-8"?><testsuites><testsuite name="pytest">
<testcase classname="tests.test_sac" name="test_learns" time="37.5"><properties>
<property name="measured" value="0.85"/><property name="bound" value="0.75"/></properties></testcase>
<testcase classname="tests.test_population" name="test_population_learns" time="55.0"><failure message="x"/></testcase>
<testcase classname="tests.test_latent" name="test_vae_learns" time="0.0"><skipped message="y"/></testcase>
</testsuite></testsuites>""")
    results = tool("learning_margins").junit_results(xml)
    assert results == {
        "test_learns": {"outcome": "passed", "seconds": 37.5, "measured": "0.85", "bound": "0.75"},
        "test_population_learns": {"outcome": "FAILED", "seconds": 55.0},
        "test_vae_learns": {"outcome": "skipped", "seconds": 0.0},
    }


def test_thesis_estimate_times_a_sac_population_and_an_evaluation():
    estimate = tool("thesis_estimate")
    tiny = {**estimate.thesis_config()["sac"]["hyperparameters"], "start_buffer_size": 20, "train_iterations": 2,
            "actor_hidden": [16], "critic_hidden": [16], "batch_size": 8}  # fmt: skip
    assert estimate.sac_seconds_per_episode("latent", 2, tiny, episodes=1, n_seeds=2) > 0
    assert estimate.evaluation_seconds(2, grid_size=3) > 0


@pytest.mark.parametrize("scoring", [["--targets", "4"], ["--grid-size", "2"]], ids=["targets", "grid"])
def test_screen_sac_setting_trains_each_setting_and_scores_each_seed(tmp_path, capsys, scoring):
    out = tmp_path / "screen.json"
    # the smoke config's budget, cut to two 100-step episodes of small networks
    short = {"n_episodes": 2, "actor_hidden": [16], "critic_hidden": [16]}
    argv = ["--config", str(PROJECT / "config/smoke.yaml"), "--variant", "baseline", "--n-joints", "2",
            "--seeds", "0", "1", *scoring, f"ref={json.dumps(short)}",
            f"batch16={json.dumps({**short, 'batch_size': 16})}", "--out", str(out)]  # fmt: skip
    assert tool("screen_sac_setting").main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == ["ref", "batch16"]
    assert ("the 2 x 2 grid" if "--grid-size" in scoring else "4 eq. 4.4 targets") in lines[0]
    results = json.loads(out.read_text())["results"]
    assert list(results) == ["ref", "batch16"] and json.loads(results["batch16"]["overrides"])["batch_size"] == 16
    assert all(len(r["solved"]) == 2 and 0 <= r["mean"] <= 1 and r["cpu_seconds"] > 0 for r in results.values())


def test_screen_sac_setting_refuses_a_setting_without_json(capsys):
    with pytest.raises(SystemExit) as exit:
        tool("screen_sac_setting").main(["--n-joints", "2", "ref"])
    assert exit.value.code == 2
    assert "setting 'ref' is not NAME=JSON" in capsys.readouterr().err


def test_suite_timeline_records_each_test_and_sums_them_by_worker_and_file(tmp_path, monkeypatch, capsys):
    """The plugin's hook writes a line per test (its worker's file); the summary adds them up per file."""
    timeline = tool("suite_timeline")
    monkeypatch.setenv("TIMELINE_DIR", str(tmp_path))
    monkeypatch.setenv("PYTEST_XDIST_WORKER", "gw1")

    class Item:
        nodeid = "tests/test_a.py::test_one"

    steps = timeline.pytest_runtest_protocol(Item(), None)  # a hookwrapper: a generator around the test
    next(steps)
    sum(range(10**5))  # the test's work
    with pytest.raises(StopIteration):
        next(steps)
    ((start, end, cpu, test),) = [line.split("\t") for line in (tmp_path / "gw1.tsv").read_text().splitlines()]
    assert test == Item.nodeid and float(end) >= float(start) and float(cpu) >= 0
    (tmp_path / "second.tsv").write_text("100.0\t130.0\t12.5\ttests/test_b.py::test_x\n"
                                         "130.0\t140.0\t2.5\ttests/test_b.py::test_y\n")  # fmt: skip
    assert timeline.main([str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "second: 2 tests" in out and "40 s wall      15 CPU-s  tests/test_b.py" in out
    assert "gw1: 1 tests" in out and "tests/test_a.py" in out


def test_suite_timeline_refuses_a_folder_without_a_timeline(tmp_path, capsys):
    assert tool("suite_timeline").main([str(tmp_path)]) == 2
    assert "no <worker>.tsv file" in capsys.readouterr().err
