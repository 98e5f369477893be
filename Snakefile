# The ikrl workflow: one DAG from the config to reports/table_6_1.csv and the figures.
#
#   snakemake --cores 2 reports/table_6_1.csv                             # default config
#   snakemake --cores 2 reports/table_6_1.csv --configfile config/thesis.yaml  # targets before --configfile
#
# Run from the project root: Snakemake finds this Snakefile and applies profiles/default (2 cores; it
# looks for profiles/ beside the Snakefile). Rules (workflow/rules/*.smk) only wire stages; every job is one
# `ikrl ...` command (src/ikrl/cli.py) and one MLflow run. The map: docs/architecture.md.

import os
import sys

from snakemake.utils import min_version

from ikrl import kernels
from ikrl.io import load_yaml
from ikrl.validation import check_workflow_config

min_version("9.0")


# The default config only when no --configfile is given: a given config replaces it whole. Snakemake's
# replace-workflow-config (default profile) does that in the main process only; the jobs a remote executor
# spawns (SLURM) get --configfiles without it and would otherwise merge config.yaml's keys into their config,
# running other settings than the main process planned (see snakemake/spawn_jobs.py).
# A YAML syntax error names the file and line (Snakemake's message names neither). A --configfile that is
# broken, missing, a directory or no mapping fails inside Snakemake before this runs (its command line loads
# every --configfile before it reads this file): `ikrl check-config FILE`, which `make report` runs first,
# names it in one line.
for path in workflow.overwrite_configfiles or ["config/config.yaml"]:
    try:
        load_yaml(path)
    except ValueError as error:
        print(f"config error: {error}", file=sys.stderr)
        sys.exit(2)

if not workflow.overwrite_configfiles:

    configfile: "config/config.yaml"


report: "workflow/report/workflow.rst"


# Unknown keys and wrong types at any key (the schema), and settings the JSON schema cannot check (typed
# hyperparameter objects, keys that select nothing, a VAE experiment without latent sizes), fail here before
# the rules read the config and before any job: one line naming the dotted key, exit code 2
# (ikrl.validation.check_workflow_config; the schema's defaults are filled in here).
try:
    check_workflow_config(config, "workflow/schemas/config.schema.yaml")
except ValueError as error:
    print(f"config error: {error}", file=sys.stderr)
    sys.exit(2)

# kernels: pinned puts MKL_CBWR=COMPATIBLE into this process's environment, which every job inherits
# (local jobs and sbatch's --export=ALL alike) and reads before its libraries load.
try:
    kernels.apply(config.get("kernels", "default"))
except ValueError as error:
    print(f"config error: {error}", file=sys.stderr)
    sys.exit(2)


include: "workflow/rules/common.smk"
include: "workflow/rules/solvers.smk"
include: "workflow/rules/evaluate.smk"
include: "workflow/rules/latent.smk"
include: "workflow/rules/sac.smk"
include: "workflow/rules/report.smk"
# On demand (`snakemake analyses`): no input of the default target.
include: "workflow/rules/analyses.smk"


rule all:
    default_target: True
    input:
        paths.TABLE_6_1,


# One MLflow parent run per workflow invocation that runs jobs; the database and the
# experiment are created here, once, before jobs fan out (not in dry runs).
onstart:
    from ikrl import tracking

    try:
        tracking.init_tracking(EXPERIMENT, PROJECT_ROOT, tags={"config": CONFIG_NAME})
        os.environ[tracking.PARENT_RUN_ENV] = tracking.start_parent_run(
            EXPERIMENT, PROJECT_ROOT, run_name=f"workflow-{CONFIG_NAME}", tags={"config": CONFIG_NAME}
        )
    except tracking.TrackingServerUnreachable as error:
        # One line instead of a traceback, and no job starts (each would fail the same way).
        print(f"onstart: {error}", file=sys.stderr)
        sys.exit(1)


onsuccess:
    from ikrl import tracking

    if tracking.PARENT_RUN_ENV in os.environ:
        try:
            tracking.end_parent_run(os.environ[tracking.PARENT_RUN_ENV], "FINISHED", PROJECT_ROOT)
        except tracking.TrackingServerUnreachable as error:
            print(
                f"onsuccess: the parent run stays RUNNING (ikrl mlflow-cleanup ends it): {error}", file=sys.stderr
            )
            sys.exit(1)


onerror:
    from ikrl import tracking

    if tracking.PARENT_RUN_ENV in os.environ:
        try:
            tracking.end_parent_run(os.environ[tracking.PARENT_RUN_ENV], "FAILED", PROJECT_ROOT)
        except tracking.TrackingServerUnreachable as error:
            # Snakemake still reports the failed jobs and exits non-zero.
            print(f"onerror: the parent run stays RUNNING (ikrl mlflow-cleanup ends it): {error}", file=sys.stderr)
