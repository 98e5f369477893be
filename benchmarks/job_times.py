"""Per-rule job times and memory from a workflow run's `benchmark:` files.

Every rule writes ``results/<config>/benchmarks/<rule>/<wildcards>.tsv`` (or
``<rule>.tsv`` for a rule without wildcards), Snakemake's benchmark format: ``s`` is the
job's wall time in seconds, ``max_rss`` its peak resident memory in MB.

    python benchmarks/job_times.py results/smoke            # a markdown table
    python benchmarks/job_times.py results/smoke --json     # the same numbers as JSON

The SLURM profile's resources (profiles/slurm/config.yaml) are sized from these
numbers; see docs/cluster.md.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path


def read_benchmark(path: Path) -> dict[str, float]:
    """The first data row of one benchmark TSV: wall seconds and peak RSS (MB; NaN if not measured)."""
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(handle, delimiter="\t"))
    if not rows:
        raise ValueError(f"{path}: benchmark file has no data row")

    def number(key: str) -> float:
        value = rows[0].get(key, "")
        try:
            return float(value)
        except ValueError:  # Snakemake writes "NA" when it could not measure
            return math.nan

    seconds = number("s")
    if math.isnan(seconds):
        raise ValueError(f"{path}: no wall time (column 's')")
    return {"s": seconds, "max_rss": number("max_rss")}


def rule_of(path: Path, bench_dir: Path) -> str:
    """``<rule>/<wildcards>.tsv`` or ``<rule>.tsv``: the rule is the first path component."""
    parts = path.relative_to(bench_dir).parts
    return parts[0] if len(parts) > 1 else path.stem


def job_times(results_dir: Path) -> dict[str, dict[str, float]]:
    """Per rule: jobs, total/mean/max seconds and max RSS in MB, over every benchmark file."""
    bench_dir = results_dir / "benchmarks"
    files = sorted(bench_dir.rglob("*.tsv"))
    if not files:
        raise FileNotFoundError(f"no benchmark files under {bench_dir} (has the workflow run there?)")
    by_rule: dict[str, list[dict[str, float]]] = {}
    for path in files:
        by_rule.setdefault(rule_of(path, bench_dir), []).append(read_benchmark(path))
    summary = {}
    for rule, rows in sorted(by_rule.items()):
        seconds = [row["s"] for row in rows]
        rss = [row["max_rss"] for row in rows if not math.isnan(row["max_rss"])]
        summary[rule] = {
            "jobs": len(rows),
            "total_s": round(sum(seconds), 2),
            "mean_s": round(sum(seconds) / len(seconds), 2),
            "max_s": round(max(seconds), 2),
            "max_rss_mb": round(max(rss), 1) if rss else None,
        }
    return summary


def markdown(summary: dict[str, dict[str, float]]) -> str:
    lines = ["| rule | jobs | mean s | max s | max RSS MB |", "|---|---|---|---|---|"]
    for rule, row in summary.items():
        rss = "n/a" if row["max_rss_mb"] is None else f"{row['max_rss_mb']:.0f}"
        lines.append(f"| {rule} | {row['jobs']} | {row['mean_s']:.1f} | {row['max_s']:.1f} | {rss} |")
    jobs = sum(row["jobs"] for row in summary.values())
    total = sum(row["total_s"] for row in summary.values())
    lines.append(f"| **all** | {jobs} | | | |")
    lines.append("")
    lines.append(f"{jobs} jobs, {total:,.0f} job-seconds in total.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results_dir", type=Path, help="a results/<config> directory of a finished run")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a markdown table")
    args = parser.parse_args(argv)
    try:
        summary = job_times(args.results_dir)
    except (FileNotFoundError, ValueError) as error:
        print(f"job_times: {error}", file=sys.stderr)
        return 1
    print(json.dumps(summary, indent=2) if args.json else markdown(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
