# Paths, wildcard constraints and the job description every rule hands to `ikrl`.

import json
from pathlib import Path

from ikrl import grid
from ikrl.solvers import SOLVERS as SOLVER_REGISTRY
from ikrl.variants import POLICY_VARIANTS

CONFIG_NAME = config["name"]
EXPERIMENT = config["mlflow"]["experiment"]
# Jobs run in the working directory; MLflow's default store and artifacts live there.
PROJECT_ROOT = str(Path.cwd())

# Results are keyed by config name, so switching configs never mixes their numbers.
RESULTS = f"results/{CONFIG_NAME}"
LOGS = f"logs/{CONFIG_NAME}"
BENCH = f"{RESULTS}/benchmarks"
FIGURES = "reports/figures"

SOLVERS = list(SOLVER_REGISTRY)  # ikrl.solvers
# Every SAC variant (src/ikrl/variants.py); a config trains the ones in `sac.variants`.
SAC_VARIANTS = list(POLICY_VARIANTS)
VARIANTS = SAC_VARIANTS + SOLVERS
# The latent actors freeze the checkpoint this table selected for their (kind, loss, N, latent dim).
TABLE_5_1 = "reports/table_5_1.csv"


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
    """The environment's rules (config `env`), as `ikrl` flags; `n_time_steps` overrides the episode length."""
    env = config["env"]
    flags = (
        f"--segment-length {env['segment_length']} --n-time-steps {n_time_steps or env['n_time_steps']} "
        f"--epsilon {env['epsilon']} --bonus {env['bonus']}"
    )
    return flags + ("" if env["normalize"] else " --no-normalize")


def evaluation_file(variant, n_joints, seed):
    return f"{RESULTS}/evaluation/{variant}/N{n_joints}_seed{seed}.csv"


def policy_file(variant, n_joints, seed):
    return f"{RESULTS}/sac/{variant}/N{n_joints}_seed{seed}/policy.pt"


def history_file(variant, n_joints, seed):
    return f"{RESULTS}/sac/{variant}/N{n_joints}_seed{seed}/history.csv"


def trajectory_file(variant, n_joints, seed):
    return f"{RESULTS}/trajectories/{variant}/N{n_joints}_seed{seed}.csv"


def angles_file(variant, n_joints, seed):
    return f"{RESULTS}/visited_angles/{variant}/N{n_joints}_seed{seed}.npy"


def dataset_file(loss, n_joints):
    """Distance-loss models learn from POSITION datasets, imitation ones from ACTION datasets."""
    target_mode = "action" if loss == "imitation" else "position"
    return f"{RESULTS}/datasets/target_gaussian_{target_mode}/N{n_joints}_seed{config['datasets']['seed']}.npz"


def latent_run_file(kind, loss, n_joints, latent_dim, seed, name):
    """A file of one latent training run: best.pt, last.pt or history.csv."""
    return f"{RESULTS}/latent/{kind}_{loss}/N{n_joints}_z{latent_dim}_seed{seed}/{name}"


def latent_groups():
    """Every (kind, loss, N, latent dim) of the config's latent experiments (latent dim 0: supervised)."""
    return grid.latent_groups(config)


def latent_best_checkpoints():
    """best.pt of every latent run: Table 5.1 selects among them per (kind, loss, N, latent dim)."""
    seeds = config["latent"]["seeds"]
    return [latent_run_file(k, l, n, d, s, "best.pt") for k, l, n, d in latent_groups() for s in seeds]


def latent_kinds_and_losses():
    return sorted({(kind, loss) for kind, loss, _, _ in latent_groups()})


def sac_n_joints(variant):
    """The N values a variant trains on: `sac.n_joints_by_variant[variant]`, else `sac.n_joints`."""
    return grid.sac_n_joints(config, variant)


def sac_runs():
    """Every (variant, N, seed) the config trains."""
    return grid.sac_runs(config)


def sac_seed_groups():
    """The seeds of each train_sac job (one population each, `sac.seeds_per_job`)."""
    return grid.sac_seed_groups(config)


def sac_runtime_minutes(n_seeds):
    """A cluster's time limit for one population job (config/thesis.yaml sizes): a thesis SAC run
    alone is ~5-13 min here; batched, each further seed adds about a third of that; 4x for slower cores."""
    return 60 + 20 * (n_seeds - 1)


# A population job's files: the path helpers above with its wildcards for (variant, N), so
# policy_file(*CELL, seed) is an output pattern of one seed, and per_seed(*_file) the `{seed}`
# template that `ikrl --seeds` fills in for every seed of the job.
CELL = ("{variant}", "{n_joints}")


def per_seed(file):
    """Params function: ``file(variant, N, "{seed}")`` of one job, the seed left for `ikrl --seeds`."""
    return lambda wildcards: file(wildcards.variant, wildcards.n_joints, "{seed}")


def latent_table_input(variant):
    """train_sac's input: Table 5.1 for the variants that act through a latent model, else nothing."""
    return [TABLE_5_1] if POLICY_VARIANTS[variant].uses_latent_model else []


def latent_table_flag(wildcards, input):
    return f"--latent-table {input.latent_table}" if input.latent_table else ""


def sac_hyperparameters(n_joints):
    """The SACConfig fields for one N, as JSON: `hyperparameters`, then `by_n_joints[N]` over it."""
    sac = config["sac"]
    by_n = {int(n): overrides for n, overrides in sac["by_n_joints"].items()}  # YAML keys may be int or str
    merged = {**sac["hyperparameters"], **by_n.get(int(n_joints), {})}
    return json.dumps(merged, sort_keys=True)


def check_sac_config():
    """Fail before any job when the SAC hyperparameters are not valid SACConfig fields."""
    from ikrl.sac.config import SACConfig
    from ikrl.variants import sac_config

    sac = config["sac"]
    grid.check_selections(config)  # keys that select nothing
    for n in sorted({n for v in sac["variants"] for n in sac_n_joints(v)} | set(sac["n_joints"])):
        try:
            SACConfig.from_dict(json.loads(sac_hyperparameters(n)))
            for variant in sac["variants"]:  # its own overrides over them (ikrl.variants)
                if n in sac_n_joints(variant):
                    sac_config(variant, json.loads(sac_hyperparameters(n)))
        except ValueError as error:
            raise ValueError(f"config key sac.hyperparameters (N = {n}): {error}") from None
    if unused := sorted(set(sac["n_joints_by_variant"] or {}) - set(sac["variants"])):
        raise ValueError(f"config key sac.n_joints_by_variant names variants not in sac.variants: {unused}")
    # A latent variant needs its latent-model group trained at each of its N (Table 5.1 row).
    groups = set(latent_groups())
    for variant in sac["variants"]:
        v = POLICY_VARIANTS[variant]
        for n in sac_n_joints(variant) if v.uses_latent_model else []:
            if (v.latent_kind, v.loss, n, v.latent_dim or 0) not in groups:
                raise ValueError(
                    f"config key sac.variants: {variant} at N = {n} acts through the {v.latent_kind} model "
                    f"(loss {v.loss}, latent dim {v.latent_dim}), but latent.experiments trains no such model"
                )


def check_latent_config():
    """Fail before any job when a latent experiment's hyperparameters are not LatentConfig fields."""
    from ikrl.latent import LatentConfig

    for kind, loss, n, d in latent_groups():
        try:
            LatentConfig.thesis(kind, n, latent_dim=d or None, loss=loss, **config["latent"]["hyperparameters"][kind])
        except (TypeError, ValueError) as error:
            raise ValueError(f"config key latent.hyperparameters.{kind} ({kind}, {loss}, N = {n}): {error}") from None


def policy_evaluations():
    return [evaluation_file(v, n, s) for v, n, s in sac_runs()]


def solver_evaluations():
    """Classical solvers are deterministic: one evaluation (seed 0) per (solver, N)."""
    return [
        evaluation_file(solver, n, 0)
        for solver in config["solvers"]["variants"]
        for n in config["solvers"]["n_joints"]
    ]


def table_evaluations():
    return [*solver_evaluations(), *policy_evaluations()]
