"""Where the test suite's time goes: each test's wall and CPU seconds, per worker, and a summary by file.

    TIMELINE_DIR=/tmp/timeline PYTHONPATH=tools PYTEST_ADDOPTS="-p suite_timeline" \\
        tests/run_suite.sh MKL_CBWR=AVX2 ATEN_CPU_CAPABILITY=avx2      # both passes of `make test`, recorded
    python tools/suite_timeline.py /tmp/timeline                        # the summary

As a pytest plugin (``-p suite_timeline``) it appends a line per test to ``$TIMELINE_DIR/<worker>.tsv`` (the
pytest-xdist worker, ``main`` for a plain run, ``second`` for the second pass, which sets ``MKL_CBWR``): start,
end, and the CPU seconds of the test's process and of the child processes it waited for (``os.times``), setup and
teardown included. Jobs that run under another daemon (the SLURM test's sbatch jobs, an MLflow server) are not
counted. As a script it prints, per worker, its span and totals, and its files by wall seconds. A developer's tool
of the test suite; CONTRIBUTING.md quotes what it measured.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections import defaultdict
from pathlib import Path

import pytest


def _worker() -> str:
    return os.environ.get("PYTEST_XDIST_WORKER") or ("second" if "MKL_CBWR" in os.environ else "main")


def _cpu_seconds() -> float:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    start, cpu = time.time(), _cpu_seconds()
    yield
    out = Path(os.environ.get("TIMELINE_DIR", "timeline"))
    out.mkdir(parents=True, exist_ok=True)
    with (out / f"{_worker()}.tsv").open("a") as f:
        f.write(f"{start:.2f}\t{time.time():.2f}\t{_cpu_seconds() - cpu:.2f}\t{item.nodeid}\n")


def read(folder: Path) -> dict[str, list[tuple[float, float, float, str]]]:
    """{worker: [(start, end, cpu seconds, test id), ...]} from a timeline folder."""
    rows = {}
    for path in sorted(folder.glob("*.tsv")):
        lines = [line.split("\t") for line in path.read_text().splitlines() if line]
        rows[path.stem] = [(float(a), float(b), float(c), test) for a, b, c, test in lines]
    if not rows:
        raise ValueError(f"{folder}: no <worker>.tsv file (run the suite with -p suite_timeline)")
    return rows


def summary(rows: dict[str, list[tuple[float, float, float, str]]], top: int = 6) -> list[str]:
    t0 = min(start for tests in rows.values() for start, *_ in tests)
    lines = []
    for worker, tests in rows.items():
        wall, cpu = sum(end - start for start, end, *_ in tests), sum(c for _, _, c, _ in tests)
        span = f"{tests[0][0] - t0:.0f}-{tests[-1][1] - t0:.0f} s"
        lines.append(f"{worker}: {len(tests)} tests, {span}, {wall:.0f} s wall, {cpu:.0f} CPU-s")
        by_file: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0])
        for start, end, c, test in tests:
            by_file[test.split("::")[0]][0] += end - start
            by_file[test.split("::")[0]][1] += c
        for name, (w, c) in sorted(by_file.items(), key=lambda item: -item[1][0])[:top]:
            lines.append(f"  {w:7.0f} s wall {c:7.0f} CPU-s  {name}")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="the TIMELINE_DIR of a recorded run")
    parser.add_argument("--top", type=int, default=6, help="files listed per worker (default 6)")
    args = parser.parse_args(argv)
    try:
        print("\n".join(summary(read(args.folder), args.top)))
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
