"""`snakemake --lint` of the workflow under every committed config, in one process (`make test` runs it first).

    python tests/lint_workflow.py          # from the project root; exit 1 if any config has a lint or fails

A base config (``config/config.yaml``, ``smoke.yaml``, ``thesis.yaml``) is linted alone, an overlay (first line
``# Overlay on config/BASE.yaml``, as ``tests/test_grid.py`` holds them) on top of its base, as it is run:
``--configfile config/BASE.yaml config/OVERLAY.yaml``. A config that reuses another's latent models
(``latent.selection_from``) is refused until those configs' Tables 5.1 exist; where one does not, its merged config
is linted without the variants that need it, as ``tests/test_grid.py`` checks it. One process for all: the
imports (Snakemake's, the package's) are paid once, each further config costs a fraction of a second.
"""

from __future__ import annotations

import re
import sys
import tempfile
from pathlib import Path

import yaml

OVERLAY = re.compile(r"# Overlay on (config/\w+\.yaml)")


def config_runs(project: Path) -> list[list[str]]:
    """The --configfile arguments of each committed config: [base] or [base, overlay]."""
    runs = []
    for path in sorted((project / "config").glob("*.yaml")):
        first_line = path.read_text().splitlines()[0]
        overlay = OVERLAY.match(first_line)
        runs.append([overlay[1], f"config/{path.name}"] if overlay else [f"config/{path.name}"])
    return runs


def without_missing_selection(project: Path, files: list[str], scratch: Path) -> list[str]:
    """``files`` as they are, or one merged config without the latent variants whose Table 5.1 is missing."""
    from snakemake.utils import update_config

    from ikrl import grid
    from ikrl.variants import POLICY_VARIANTS

    config: dict = {}
    for name in files:
        update_config(config, yaml.safe_load((project / name).read_text()))
    if all((project / table).is_file() for table in grid.selection_tables(config)):
        return files
    variants = [v for v in config["sac"]["variants"] if not POLICY_VARIANTS[v].uses_latent_model]
    by_variant = config["sac"].get("n_joints_by_variant") or {}
    config["sac"]["variants"] = variants
    config["sac"]["n_joints_by_variant"] = {v: n for v, n in by_variant.items() if v in variants}
    merged = scratch / f"{Path(files[-1]).stem}.yaml"
    merged.write_text(yaml.safe_dump(config, sort_keys=False))
    return [str(merged)]


def lint(files: list[str]) -> bool:
    """True when ``snakemake --lint --configfile FILES`` finds nothing."""
    from snakemake.cli import args_to_api, parse_args

    parser, args = parse_args(["--lint", "--configfile", *files])
    try:
        return bool(args_to_api(args, parser))
    except SystemExit as exit:  # the Snakefile refuses a config with exit 2
        return exit.code == 0


def main(argv: list[str] | None = None) -> int:
    project = Path.cwd()
    failed = []
    with tempfile.TemporaryDirectory(prefix="ikrl-lint-") as scratch:
        for files in config_runs(project):
            linted = without_missing_selection(project, files, Path(scratch))
            note = "" if linted == files else " (without the latent variants: its selection's Table 5.1 is missing)"
            clean = lint(linted)
            print(f"snakemake --lint --configfile {' '.join(files)}: {'clean' if clean else 'LINTS'}{note}", flush=True)
            if not clean:
                failed.append(" ".join(files))
    if failed:
        print(f"workflow lint: {len(failed)} config(s) with lints or errors: {'; '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
