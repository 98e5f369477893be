# Paths, wildcard constraints and the job description every rule hands to `ikrl`. Which runs and
# figures a config asks for is decided in the package (ikrl.grid, ikrl.figure_catalogue); the file
# layout is ikrl.paths.

import json
import shlex
from pathlib import Path

from ikrl import figure_catalogue, grid, paths
from ikrl.env import env_flags
from ikrl.latent.kinds import LATENT_KINDS
from ikrl.solvers import SOLVERS as SOLVER_REGISTRY
from ikrl.variants import POLICY_VARIANTS

CONFIG_NAME = config["name"]
# The latent model kinds' wildcard constraint, from their registry.
LATENT_KIND_PATTERN = "|".join(LATENT_KINDS)
EXPERIMENT = config["mlflow"]["experiment"]
# Jobs run in the working directory; MLflow's default store and artifacts live there.
PROJECT_ROOT = str(Path.cwd())

# Results are keyed by config name, so switching configs never mixes their numbers.
FILES = paths.ResultFiles(CONFIG_NAME)
RESULTS = FILES.root
LOGS = f"logs/{CONFIG_NAME}"
BENCH = FILES.benchmarks

SOLVERS = list(SOLVER_REGISTRY)  # ikrl.solvers
# Every SAC variant (src/ikrl/variants.py); a config trains the ones in `sac.variants`.
SAC_VARIANTS = list(POLICY_VARIANTS)
VARIANTS = SAC_VARIANTS + SOLVERS
# Reports too: reports/<config name>/ holds this config's tables and figures, beside other configs'.
REPORTS = paths.ReportFiles(CONFIG_NAME)


wildcard_constraints:
    n_joints=r"\d+",
    seed=r"\d+",
    variant="|".join(VARIANTS),
    solver="|".join(SOLVERS),


def job(rule_name, **extra):
    """Params function: what `ikrl --job` needs to make this job one MLflow run. ``extra``: more
    key-value pairs that name the job beside its wildcards (a population's ``seeds``)."""

    def describe(wildcards):
        return json.dumps(
            {
                "experiment": EXPERIMENT,
                "config_name": CONFIG_NAME,
                "rule": rule_name,
                "wildcards": {**dict(wildcards.items()), **extra},
            },
            sort_keys=True,
        )

    return describe


def env_args(n_time_steps=None):
    """The environment's rules (config `env`, ikrl.env.EnvRules), as `ikrl` flags; `n_time_steps` overrides
    the episode length."""
    env = config["env"]
    return env_flags({**env, "n_time_steps": n_time_steps or env["n_time_steps"]})


evaluation_file = FILES.evaluation
policy_file = FILES.policy
history_file = FILES.history
trajectory_file = FILES.trajectory
angles_file = FILES.visited_angles
latent_run_file = FILES.latent_run


def dataset_file(loss, n_joints):
    return FILES.dataset(loss, n_joints, config["datasets"]["seed"])


def latent_best_checkpoints():
    """best.pt of every latent run: Table 5.1 selects among them per (kind, loss, N, latent dim)."""
    seeds = config["latent"]["seeds"]
    return [latent_run_file(k, l, n, d, s, "best.pt") for k, l, n, d in grid.latent_groups(config) for s in seeds]


def sac_runs():
    """Every (variant, N, seed) the config trains."""
    return grid.sac_runs(config)


def sac_seed_groups():
    """The seeds of each train_sac job (one population each, `sac.seeds_per_job`)."""
    return grid.sac_seed_groups(config)


def sac_runtime_minutes(n_seeds):
    """A cluster's time limit for one population job (config/thesis.yaml sizes): one seed's run plus a
    third of it per further seed (a batched seed's cost), with room for cores 4x slower than the ones
    measured (docs/cluster.md; `ikrl job-times` prints the measured job times)."""
    return 60 + 20 * (n_seeds - 1)


# A population job's files: the path helpers above with its wildcards for (variant, N), so
# policy_file(*CELL, seed) is an output pattern of one seed, and per_seed(*_file) the `{seed}`
# template that `ikrl --seeds` fills in for every seed of the job.
CELL = ("{variant}", "{n_joints}")


def per_seed(file):
    """Params function: ``file(variant, N, "{seed}")`` of one job, the seed left for `ikrl --seeds`."""
    return lambda wildcards: file(wildcards.variant, wildcards.n_joints, "{seed}")


def latent_table_input(wildcards):
    """train_sac's input: for a variant that acts through a latent model, the Table 5.1 that selected its
    checkpoint at this N (this config's, or another's: latent.selection_from), else nothing."""
    if not POLICY_VARIANTS[wildcards.variant].uses_latent_model:
        return []
    return [grid.latent_selection_table(config, wildcards.variant, int(wildcards.n_joints))]


def latent_table_flag(wildcards, input):
    return f"--latent-table {input.latent_table}" if input.latent_table else ""


def learning_curve_flag():
    """`--learning-curve JSON` where `sac.learning_curve` is set (ikrl.grid.learning_curve), else nothing."""
    curve = grid.learning_curve(config)
    return "" if curve is None else f"--learning-curve {shlex.quote(json.dumps(curve, sort_keys=True))}"


def sac_hyperparameters(n_joints):
    """The SACConfig fields for one N, as JSON (ikrl.grid.sac_hyperparameters)."""
    return json.dumps(grid.sac_hyperparameters(config, n_joints), sort_keys=True)


def table_evaluations():
    """Table 6.1's inputs: every solver's and every policy's evaluation."""
    return [evaluation_file(*run) for run in [*grid.solver_runs(config), *sac_runs()]]


# The figure families of the report rules (ikrl.figure_catalogue), one rule each.


def figure_outputs(family):
    """The rule's outputs: per output name, a report item per figure of the family."""
    return {name: [report(f.path, **f.report) for f in figures] for name, figures in family.items()}


CLASSICAL = figure_catalogue.classical(config)
VALIDATION_CURVES = figure_catalogue.validation_curves(config)
TRAINING = figure_catalogue.training(config)
ANGLES = figure_catalogue.angles(config)
POLICY_PANELS = figure_catalogue.policy_panels(config)
SOLVER_MAPS = figure_catalogue.solver_maps(config, "{solver}")  # its paths are patterns of {solver}
SUMMARY_FIGURE = figure_catalogue.summary_figure(config)


# The on-demand analyses (analyses.smk): what each one reads, and the flags every one takes from the config.


def analysis_inputs(w):
    """Every seed's policy of the (variant, N) an analysis reads."""
    return [policy_file(w.variant, w.n_joints, seed) for seed in config["sac"]["seeds"]]


def perfect_critic_flags(n_joints):
    """analyses/perfect_critic.py's flags at N: the config's actor and budget (ikrl.grid.perfect_critic_settings)."""
    settings = grid.perfect_critic_settings(config, int(n_joints))
    return (
        f"--updates {settings['updates']} --batch-size {settings['batch_size']} --lr {settings['lr']}"
        f" --actor-hidden {' '.join(map(str, settings['actor_hidden']))}"
        f" --seeds {' '.join(map(str, settings['seeds']))}"
    )


# The analyses' shared flags: the config's seeds, and the evaluation task (the grid, the success radius and, for the
# analyses that roll out, the episode budget), so that each analysis measures the task its config's tables do.
SEED_FLAGS = f"--seeds {' '.join(map(str, config['sac']['seeds']))}"
GRID_FLAGS = f"--grid-size {config['evaluation']['grid_size']} --epsilon {config['env']['epsilon']}"
TASK_FLAGS = f"{GRID_FLAGS} --n-time-steps {config['env']['n_time_steps']}"
