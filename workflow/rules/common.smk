# Paths, wildcard constraints and the job description every rule hands to `ikrl`.

import json
from pathlib import Path

CONFIG_NAME = config["name"]
EXPERIMENT = config["mlflow"]["experiment"]
# Jobs run in the working directory; MLflow's default store and artifacts live there.
PROJECT_ROOT = str(Path.cwd())

# Results are keyed by config name, so switching configs never mixes their numbers.
RESULTS = f"results/{CONFIG_NAME}"
LOGS = f"logs/{CONFIG_NAME}"
BENCH = f"{RESULTS}/benchmarks"
FIGURES = "reports/figures"

SOLVERS = ["ccd", "fabrik", "dls"]
VARIANTS = [
    "baseline",
    "latent_2",
    "latent_4",
    "latent_8",
    "latent_imitation_4",
    "super_distance",
    "super_imitation",
] + SOLVERS


wildcard_constraints:
    n_joints=r"\d+",
    seed=r"\d+",
    variant="|".join(VARIANTS),
    solver="|".join(SOLVERS),


def job(rule_name):
    """Params function: what `ikrl --job` needs to make this job one MLflow run."""

    def describe(wildcards):
        return json.dumps(
            {
                "experiment": EXPERIMENT,
                "config_name": CONFIG_NAME,
                "rule": rule_name,
                "wildcards": dict(wildcards.items()),
            },
            sort_keys=True,
        )

    return describe


def env_args():
    """The environment's rules (config `env`), as `ikrl` flags."""
    env = config["env"]
    flags = (
        f"--segment-length {env['segment_length']} --n-time-steps {env['n_time_steps']} "
        f"--epsilon {env['epsilon']} --bonus {env['bonus']}"
    )
    return flags + ("" if env["normalize"] else " --no-normalize")


def evaluation_file(variant, n_joints, seed):
    return f"{RESULTS}/evaluation/{variant}/N{n_joints}_seed{seed}.csv"


def solver_evaluations():
    """Classical solvers are deterministic: one evaluation (seed 0) per (solver, N)."""
    return [
        evaluation_file(solver, n, 0)
        for solver in config["solvers"]["variants"]
        for n in config["solvers"]["n_joints"]
    ]


def report_figures():
    solvers = config["solvers"]
    figures = [f"{FIGURES}/fig_4_6_ccd_runtime.png"]
    figures += [f"{FIGURES}/fig_3_11_ccd_trajectory_N{n}.png" for n in config["figures"]["trajectory_n_joints"]]
    if "ccd" in solvers["variants"]:
        figures += [f"{FIGURES}/fig_6_1_ccd_sweeps_N{n}.png" for n in solvers["n_joints"]]
    figures += [
        f"{FIGURES}/fig_6_3_min_distance_{solver}_N{n}.png"
        for solver in solvers["variants"]
        for n in solvers["n_joints"]
    ]
    return figures
