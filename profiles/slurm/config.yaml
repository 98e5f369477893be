# SLURM profile (Snakemake 9, snakemake-executor-plugin-slurm 2.8, the `cluster` extra):
#
#   export MLFLOW_TRACKING_URI=http://<head-node-address>:5000      # the tracking server, see docs/cluster.md
#   snakemake --workflow-profile profiles/slurm reports/table_6_1.csv --configfile config/thesis.yaml
#
# Every job is one sbatch job that runs one `ikrl` command in this project directory, which must be on
# a file system the compute nodes share. The plugin submits with `sbatch --export=ALL` (and refuses
# --export in slurm_extra), so the variables of the shell that starts Snakemake reach every job:
# PATH (the venv's `ikrl`), MLFLOW_TRACKING_URI, and IKRL_MLFLOW_PARENT_RUN_ID, which the Snakefile's
# onstart sets after opening the workflow's parent run. tests/test_slurm.py checks this on a real SLURM.
#
# Option names checked against `snakemake --help` with plugin 2.8.0; edit the ones marked EDIT.

executor: slurm
# Jobs queued or running at once; your site's per-user limit may be lower.
jobs: 100

# --- EDIT: your site -------------------------------------------------------------------------------
# Submit without an account (SLURM then uses your default account; needed where accounting is off,
# as on the test cluster). Sites that require one: delete this line and set slurm_account below.
slurm-no-account: true
# How the plugin asks whether jobs finished: `sacct` (needs accounting, the plugin's default when it
# finds sacct) or `squeue` (works everywhere; a finished job is visible for MinJobAge, 300 s by default).
slurm-status-command: squeue
# Seconds before the first status check, and the base interval between checks (the plugin adds 10 s
# per check that finds nothing finished, up to 180 s). Our short jobs finish in under a minute.
slurm-init-seconds-before-status-checks: 20
# slurm-qos: normal          # a QoS, if your site uses them
# slurm-requeue: true        # let SLURM requeue preempted jobs (a requeued job makes a second MLflow run;
#                            # only the last one ends FINISHED)

# The compute nodes see new files on the shared file system with a delay (NFS): wait for outputs.
latency-wait: 60

# --- the same behaviour as the default profile -------------------------------------------------------
printshellcmds: true
show-failed-logs: true
rerun-incomplete: true
replace-workflow-config: true

# --- job groups -----------------------------------------------------------------------------------------
# A SAC population (train_sac: every seed of a (variant, N), or `sac.seeds_per_job` of them) and its
# evaluation (evaluate_policy) go as one sbatch job, in one allocation: the rules say so themselves
# (`group: "sac_run"`, workflow/rules/sac.smk; Snakemake ignores groups when it runs jobs locally), and
# they set their own runtime and memory from their number of seeds. The group's runtime is the sum.

# --- resources ----------------------------------------------------------------------------------------
# Sized for config/thesis.yaml from the measured `benchmark:` files (`ikrl job-times`) and
# timings at thesis size; docs/cluster.md has the table and the arithmetic.
# runtime is in minutes, mem_mb in MB. Every ikrl job is single-threaded (torch uses one thread).
default-resources:
  runtime: 15
  mem_mb: 1000
  cpus_per_task: 1
  # EDIT: uncomment where your site needs them (or leave SLURM's default partition).
  # slurm_partition: "cpu"
  # slurm_account: "my-project"

# train_sac, evaluate_policy and train_latent set their runtime and memory in their rules, from the
# seeds each job trains (workflow/rules/sac.smk, latent.smk); docs/cluster.md has
# the arithmetic. To override one here, add e.g.
#   set-resources:
#     train_latent:
#       runtime: 240
