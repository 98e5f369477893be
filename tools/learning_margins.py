"""The learning tests' margins: each learning test (pytest marker ``learning``) run under every kernel
dispatch setting of ``tests/dispatch_settings.txt`` and seed offset, its measured values beside its bound.

    python tools/learning_margins.py                      # every setting, seeds as the tests have them
    python tools/learning_margins.py --offsets 0 10 -k population   # and seeds + 10, one test

Each (setting, offset) is one ``pytest -m learning -n auto`` run; the tests record what they measured
(``record_property``) in its JUnit XML, which this script reads. A markdown table goes to stdout: a row per
(test, setting, offset) with its outcome, measured value, bound and seconds. A developer's tool of the test suite
(it runs ``tests/``), not of the package: CONTRIBUTING.md says when to run it.
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SETTINGS_FILE = ROOT / "tests" / "dispatch_settings.txt"


def dispatch_settings(path: Path = SETTINGS_FILE) -> list[dict[str, str]]:
    """Each line's environment assignments (``KEY=VALUE ...``), comments dropped; the plain setting first."""
    settings = [{}]
    for line in path.read_text().splitlines():
        words = shlex.split(line.split("#", 1)[0])
        if words:
            settings.append(dict(word.split("=", 1) for word in words))
    return settings


def run_learning_tests(env: dict[str, str], offset: int, select: str | None) -> dict[str, dict[str, str]]:
    """One pytest run of the learning tests: {test id: {outcome, measured, bound, seconds}}."""
    with tempfile.TemporaryDirectory() as tmp:
        xml = Path(tmp) / "junit.xml"
        command = [sys.executable, "-m", "pytest", "-m", "learning", "-n", "auto", "-q", "-p", "no:cacheprovider",
                   f"--learning-seed-offset={offset}", f"--junitxml={xml}", "-o", "junit_family=xunit1"]  # fmt: skip
        if select:
            command += ["-k", select]
        run = subprocess.run(command, cwd=ROOT, env={**os.environ, **env}, capture_output=True, text=True)
        if not xml.exists():  # pytest failed before running anything: say why
            raise SystemExit(
                f"pytest under {env or 'no setting'} wrote no report:\n{run.stdout[-2000:]}{run.stderr[-2000:]}"
            )
        return junit_results(xml)


def junit_results(xml: Path) -> dict[str, dict[str, str]]:
    """A JUnit XML's test cases: {name: {outcome, seconds, and the properties the test recorded}}."""
    results = {}
    for case in ET.parse(xml).getroot().iter("testcase"):
        props = {p.get("name"): p.get("value") for p in case.iter("property")}
        failed = case.find("failure") is not None or case.find("error") is not None
        outcome = "skipped" if case.find("skipped") is not None else "FAILED" if failed else "passed"
        results[case.get("name")] = {"outcome": outcome, "seconds": float(case.get("time", "nan")), **props}
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--offsets", type=int, nargs="+", default=[0], help="seed offsets (default: 0)")
    parser.add_argument("--settings", type=int, nargs="+", help="line numbers of the settings (0: none)")
    parser.add_argument("-k", dest="select", help="pytest -k expression: some learning tests only")
    args = parser.parse_args(argv)
    settings = dispatch_settings()
    chosen = [settings[i] for i in args.settings] if args.settings else settings
    print("| test | setting | seed offset | outcome | measured | bound | s |\n|---|---|---|---|---|---|---|")
    for env in chosen:
        label = " ".join(f"{k}={v}" for k, v in env.items()) or "(none)"
        for offset in args.offsets:
            for name, r in sorted(run_learning_tests(env, offset, args.select).items()):
                print(f"| {name} | {label} | {offset} | {r['outcome']} | {r.get('measured', '')} | "
                      f"{r.get('bound', '')} | {r['seconds']:.0f} |", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
