"""Per-rule job times and memory from a workflow run's `benchmark:` files (``ikrl.archive.job_times``).

Every rule writes ``results/<config>/benchmarks/<rule>/<wildcards>.tsv`` (or
``<rule>.tsv`` for a rule without wildcards), Snakemake's benchmark format: ``s`` is the
job's wall time in seconds, ``cpu_time`` its CPU seconds, ``max_rss`` its peak resident memory in MB.

    python benchmarks/job_times.py results/smoke/benchmarks            # a markdown table
    python benchmarks/job_times.py results/smoke/benchmarks --csv      # the same numbers as CSV

A published run keeps the same table as ``docs/results/<config>/job_times.csv``. The SLURM profile's
resources (profiles/slurm/config.yaml) are sized from these numbers; see docs/cluster.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ikrl.archive import job_times


def markdown(table) -> str:
    lines = ["| rule | jobs | mean s | max s | CPU s | max RSS MB |", "|---|---|---|---|---|---|"]
    for row in table.itertuples():
        rss = "n/a" if row.max_rss_mb != row.max_rss_mb else f"{row.max_rss_mb:.0f}"
        lines.append(f"| {row.rule} | {row.jobs} | {row.wall_seconds / row.jobs:.1f} | {row.max_wall_seconds:.1f} | "
                     f"{row.cpu_seconds:.0f} | {rss} |")  # fmt: skip
    lines.append(f"| **all** | {table['jobs'].sum()} | | | {table['cpu_seconds'].sum():.0f} | |")
    lines.append("")
    lines.append(f"{table['jobs'].sum()} jobs, {table['wall_seconds'].sum():,.0f} job-seconds, "
                 f"{table['cpu_seconds'].sum():,.0f} CPU-seconds in total.")  # fmt: skip
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("benchmarks", type=Path, help="a run's results/<config>/benchmarks folder")
    parser.add_argument("--csv", action="store_true", help="print CSV instead of a markdown table")
    args = parser.parse_args(argv)
    try:
        table = job_times(args.benchmarks)
    except (FileNotFoundError, ValueError) as error:
        print(f"job_times: {error}", file=sys.stderr)
        return 1
    print(table.to_csv(index=False) if args.csv else markdown(table))
    return 0


if __name__ == "__main__":
    sys.exit(main())
