"""Where the workflow's files live: one layout for the rules, the figure catalogue and anyone reading results.

Results and reports are keyed by config name (``results/<config>/...``, ``reports/<config>/...``), so switching
configs never mixes their numbers and running one config leaves every other config's tables and figures in place;
``reports/table_6_1.csv``, the workflow's main target, is a copy of the Table 6.1 of the config it last built. Each
function takes its wildcards as values or as ``{wildcard}`` strings, so a rule can use it as a pattern.
"""

from __future__ import annotations

from dataclasses import dataclass

REPORTS = "reports"
# The main target: the Table 6.1 of the config the command built (a copy of its ReportFiles.table_6_1).
TABLE_6_1 = f"{REPORTS}/table_6_1.csv"
# The analyses of a config's runs (analyses/<name>.py, rule analyses; ReportFiles.analysis), which the results
# archive carries under analyses/<name>/: of its trained policies, a file per (variant, N), and of the task its
# gamma-0 agents learn (the myopic optimum; the config's actor trained against the true reward), a file per N.
POLICY_ANALYSES = ("arm_extension", "myopic_gap")
TASK_ANALYSES = ("myopic_optimum", "perfect_critic")
ANALYSES = (*POLICY_ANALYSES, *TASK_ANALYSES)
ANALYSIS_FILE = r"(?:(?P<variant>\w+)_)?N(?P<n_joints>\d+)\.csv"
# The training jobs' benchmark files under results/<config>/benchmarks/, named by the job's wildcards: the rules
# declare them, a workflow training job keeps the ledger of its attempts beside its own (ikrl.attempts).
TRAINING_BENCHMARKS = {
    "train_sac": "train_sac/{variant}_N{n_joints}_seeds{seeds}.tsv",
    "train_latent": "train_latent/{kind}_{loss}_N{n_joints}_z{latent_dim}.tsv",
}


@dataclass(frozen=True)
class ReportFiles:
    """The tables and figures of one config, under ``reports/<config name>/``, beside every other config's."""

    config_name: str

    @property
    def root(self) -> str:
        return f"{REPORTS}/{self.config_name}"

    @property
    def figures(self) -> str:
        return f"{self.root}/figures"

    @property
    def table_5_1(self) -> str:
        return f"{self.root}/table_5_1.csv"

    @property
    def table_5_2(self) -> str:
        return f"{self.root}/table_5_2.csv"

    @property
    def table_6_1(self) -> str:
        return f"{self.root}/table_6_1.csv"

    @property
    def robustness(self) -> str:
        """Every trained policy off Table 6.1's protocol (``ikrl robustness``): the results archive carries it."""
        return f"{self.root}/robustness.csv"

    def analysis(self, name, variant, n_joints) -> str:
        """What analysis ``analyses/<name>.py`` found in one (variant, N)'s trained policies, or at one N of the task
        (``variant`` None, the ``TASK_ANALYSES``); on demand."""
        cell = f"N{n_joints}" if variant is None else f"{variant}_N{n_joints}"
        return f"{self.root}/analyses/{name}/{cell}.csv"


@dataclass(frozen=True)
class ResultFiles:
    """The files of one config's runs under ``results/<config name>/``."""

    config_name: str

    @property
    def root(self) -> str:
        return f"results/{self.config_name}"

    def figure_specs(self, family: str, digest: str) -> str:
        """A figure job's specs (``ikrl figure batch --spec-file``), named by its family and content. In
        Snakemake's own directory, not ``results/``: the rules write it while Snakemake builds the DAG, and
        a workflow that stops before any job (a bad config, no MLflow server) must leave no results behind."""
        return f".snakemake/ikrl-figure-specs/{self.config_name}/{family}-{digest}.json"

    def evaluation(self, variant, n_joints, seed) -> str:
        return f"{self.root}/evaluation/{variant}/N{n_joints}_seed{seed}.csv"

    def sac_variant(self, variant) -> str:
        """A variant's runs: ``N<n>_seed<s>/`` of each (N, seed), what the far-target analyses read."""
        return f"{self.root}/sac/{variant}"

    def policy(self, variant, n_joints, seed) -> str:
        return f"{self.sac_variant(variant)}/N{n_joints}_seed{seed}/policy.pt"

    def history(self, variant, n_joints, seed) -> str:
        return f"{self.root}/sac/{variant}/N{n_joints}_seed{seed}/history.csv"

    def trajectory(self, variant, n_joints, seed) -> str:
        return f"{self.root}/trajectories/{variant}/N{n_joints}_seed{seed}.csv"

    def visited_angles(self, variant, n_joints, seed) -> str:
        return f"{self.root}/visited_angles/{variant}/N{n_joints}_seed{seed}.npy"

    def dataset(self, loss, n_joints, seed) -> str:
        """Distance-loss models learn from POSITION datasets, imitation ones from ACTION datasets."""
        target_mode = "action" if loss == "imitation" else "position"
        return f"{self.root}/datasets/target_gaussian_{target_mode}/N{n_joints}_seed{seed}.npz"

    def latent_run(self, kind, loss, n_joints, latent_dim, seed, name) -> str:
        """A file of one latent training run: best.pt, last.pt or history.csv."""
        return f"{self.root}/latent/{kind}_{loss}/N{n_joints}_z{latent_dim}_seed{seed}/{name}"

    def solver_grid(self, solver, n_joints) -> str:
        return f"{self.root}/solvers/{solver}/N{n_joints}_grid.csv"

    def ccd_runtime(self) -> str:
        return f"{self.root}/solvers/ccd/runtime.csv"

    @property
    def benchmarks(self) -> str:
        """Snakemake's ``benchmark:`` files, ``<rule>/<job>.tsv`` (``ikrl.archive.job_times``)."""
        return f"{self.root}/benchmarks"

    def training_benchmark(self, rule: str, **wildcards) -> str:
        """A training job's benchmark file (``TRAINING_BENCHMARKS``; its wildcards name it, others are ignored)."""
        return f"{self.benchmarks}/{TRAINING_BENCHMARKS[rule].format(**wildcards)}"
