"""The figure catalogue: which figures a workflow config asks for, where each is written, what it plots.

Every figure is a :class:`Figure`: its spec (``ikrl.figure_specs``: the kind, its input files and
settings, its output path) and where it goes in the HTML report. The figures come in families, one
workflow rule each (``workflow/rules/report.smk``), each drawn by one ``ikrl figure batch`` job:
a job's start-up (Python, matplotlib, MLflow) costs more than a figure. A family maps the rule's
output names to its figures; the rule's inputs are the files its specs read (:func:`input_files`).
``config`` is a workflow config as a dict (``config/*.yaml``, schema defaults filled in).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ikrl import figure_specs, grid
from ikrl.io import atomic_output
from ikrl.paths import ReportFiles, ResultFiles
from ikrl.variants import POLICY_VARIANTS

Config = Mapping[str, Any]
CAPTIONS = "../report"  # report captions, relative to workflow/rules/


@dataclass(frozen=True)
class Figure:
    """One figure: what draws it (``spec``, whose ``out`` is its path) and its place in the HTML report."""

    spec: dict[str, Any]
    caption: str
    category: str
    labels: dict[str, str]
    subcategory: str | None = None

    @property
    def path(self) -> str:
        return self.spec["out"]

    @property
    def report(self) -> dict[str, Any]:
        """The keyword arguments of Snakemake's ``report()`` for this figure."""
        report = {"caption": self.caption, "category": self.category, "labels": self.labels}
        return report | ({"subcategory": self.subcategory} if self.subcategory else {})


Family = dict[str, list[Figure]]  # the rule's output name -> its figures


def _spec(kind: str, out: str, **fields: Any) -> dict[str, Any]:
    return {"kind": kind, "out": out, **fields}


def _label(variant: str) -> str:
    return POLICY_VARIANTS[variant].label if variant in POLICY_VARIANTS else variant


def _figures(config: Config) -> str:
    """The config's figure folder, reports/<config name>/figures."""
    return ReportFiles(config["name"]).figures


def summary_figure(config: Config) -> str:
    """Solved ratio vs N of every variant, drawn from Table 6.1 by its job (not a figure rule's)."""
    return f"{_figures(config)}/fig_summary_solved_ratio.png"


def _files(config: Config) -> ResultFiles:
    return ResultFiles(config["name"])


# ------------------------------------------------------------------ a family's figures as a job


def figures_of(family: Family) -> list[Figure]:
    return [figure for figures in family.values() for figure in figures]


def specs(family: Family) -> str:
    """The JSON list of the family's figure specs: what its rule passes to ``ikrl figure batch --specs``."""
    return figure_specs.dumps([figure.spec for figure in figures_of(family)])


def spec_file(family: Family, name: str, config: Config) -> str:
    """The family's specs (:func:`specs`) in a JSON file named by its content, written if missing: what its
    rule passes to ``ikrl figure batch --spec-file``. A file, not the JSON on the command line, because
    a shell command longer than 128 KiB cannot start (E2BIG), and the thesis config's per-policy family
    alone is ~66 KB; the name carries a hash of the content, so changed specs are a changed path and
    Snakemake reruns the rule as it did for a changed JSON param."""
    text = specs(family)
    path = Path(_files(config).figure_specs(name, hashlib.sha256(text.encode()).hexdigest()[:16]))
    if not path.exists():  # the same name holds the same content: nothing to rewrite
        with atomic_output(path) as tmp:
            tmp.write_text(text)
    return str(path)


def input_files(family: Family) -> list[str]:
    """Every file the family's figures read, each once, in order: the rule's input."""
    files = (path for figure in figures_of(family) for _, path in figure_specs.input_files(figure.spec))
    return list(dict.fromkeys(files))


# ------------------------------------------------ classical IK and datasets: Fig. 3.11-4.6, 6.1


def ccd_sweep_n_joints(config: Config) -> list[int]:
    """Fig. 3.12 / 6.1 needs CCD among the configured solvers."""
    return list(config["solvers"]["n_joints"]) if "ccd" in config["solvers"]["variants"] else []


def classical(config: Config) -> Family:
    """Fig. 4.6 (CCD runtime), 3.11 (a CCD trajectory per N), 3.12 / 6.1 (CCD sweeps per N) and, when the
    config trains latent models, Fig. 4.4 and 4.5 (the datasets' angles and end effectors)."""
    env, solvers, files = config["env"], config["solvers"], _files(config)
    segment_length, epsilon = float(env["segment_length"]), float(env["epsilon"])
    runtime = Figure(
        _spec("ccd-runtime", f"{_figures(config)}/fig_4_6_ccd_runtime.png", runtime=files.ccd_runtime()),
        f"{CAPTIONS}/fig_4_6.rst", "4 Method", {"figure": "Fig. 4.6", "N": "all"}, "CCD and datasets",
    )  # fmt: skip
    trajectories = [
        Figure(
            _spec(
                "ccd-trajectory",
                f"{_figures(config)}/fig_3_11_ccd_trajectory_N{n}.png",
                n_joints=int(n),
                budget_factor=int(solvers["budget_factor"]),
                segment_length=segment_length,
                epsilon=epsilon,
            ),
            f"{CAPTIONS}/fig_3_11.rst",
            "3 Inverse kinematics",
            {"figure": "Fig. 3.11", "N": str(n)},
        )
        for n in config["figures"]["trajectory_n_joints"]
    ]
    sweeps = [
        Figure(
            _spec("ccd-sweeps", f"{_figures(config)}/fig_6_1_ccd_sweeps_N{n}.png", grid=files.solver_grid("ccd", n)),
            f"{CAPTIONS}/fig_6_1.rst",
            "3 Inverse kinematics",
            {"figure": "Fig. 3.12 / 6.1", "N": str(n)},
        )
        for n in ccd_sweep_n_joints(config)
    ]
    seed = int(config["datasets"]["seed"])
    datasets = [
        Figure(
            _spec("uniform-ee", f"{_figures(config)}/fig_4_4_uniform_end_effectors.png", n_joints_list=[2, 5, 10, 15, 20],
                  seed=seed),
            f"{CAPTIONS}/fig_4_4.rst", "4 Method", {"figure": "Fig. 4.4", "N": "all"}, "CCD and datasets",
        ),
        Figure(
            _spec("ccd-angle-pairs", f"{_figures(config)}/fig_4_5_ccd_angle_pairs.png", n_joints=2, seed=seed,
                  title="Joint angles of CCD solutions, N = 2"),
            f"{CAPTIONS}/fig_4_5.rst", "4 Method", {"figure": "Fig. 4.5", "N": "2"}, "CCD and datasets",
        ),
    ] if config["latent"]["experiments"] else []  # fmt: skip
    return {"runtime": [runtime], "trajectories": trajectories, "sweeps": sweeps, "datasets": datasets}


# ------------------------------------------------------- per solver, every N: Fig. 6.3, 6.4


def solver_maps(config: Config, solver: str) -> Family:
    """Fig. 6.3 and 6.4 of one solver at every N, from its one (deterministic) evaluation per N.
    ``solver`` may be the rule's ``"{solver}"`` wildcard: paths and labels are then patterns."""
    files = _files(config)
    family: Family = {"min_distance": [], "steps": []}
    for n in config["solvers"]["n_joints"]:
        evaluations = [files.evaluation(solver, n, 0)]
        labels = {"variant": solver, "N": str(n)}
        family["min_distance"].append(Figure(
            _spec("min-distance", f"{_figures(config)}/fig_6_3_min_distance_{solver}_N{n}.png", evaluations=evaluations),
            f"{CAPTIONS}/fig_6_3.rst", "6 Evaluation", {"figure": "Fig. 6.3", **labels}, f"Grid maps: {solver}",
        ))  # fmt: skip
        family["steps"].append(Figure(
            _spec("steps-needed", f"{_figures(config)}/fig_6_4_steps_{solver}_N{n}.png", evaluations=evaluations),
            f"{CAPTIONS}/fig_6_4.rst", "6 Evaluation", {"figure": "Fig. 6.4", **labels}, f"Grid maps: {solver}",
        ))  # fmt: skip
    return family


# ------------------------------------------------------------ latent models: Fig. 5.1-5.5

VALIDATION_FIGURE_NUMBERS = {
    ("vae", "distance"): "Fig. 5.1 / 5.2",
    ("vae", "imitation"): "Fig. 5.3",
    ("supervised", "distance"): "Fig. 5.4",
    ("supervised", "imitation"): "Fig. 5.5",
}


def validation_curves(config: Config) -> Family:
    """Fig. 5.1-5.5: per (kind, loss), a panel per N and a curve per latent dim (or the regressor),
    each the validation distance's mean ± std over the latent seeds."""
    files, seeds = _files(config), config["latent"]["seeds"]
    curves = []
    for kind, loss in grid.latent_kinds_and_losses(config):
        panels: dict[str, dict[str, list[str]]] = {}
        for group_kind, group_loss, n, d in grid.latent_groups(config):
            if (group_kind, group_loss) == (kind, loss):
                curve = panels.setdefault(f"N = {n}", {}).setdefault(f"latent {d}" if d else "regressor", [])
                curve += [files.latent_run(kind, loss, n, d, s, "history.csv") for s in seeds]
        title = f"{kind} models, {loss} loss: validation distance (mean ± std over seeds)"
        curves.append(Figure(
            _spec("validation-curves", f"{_figures(config)}/fig_5_latent_{kind}_{loss}.png", panels=panels,
                  column="val_distance", title=title),
            f"{CAPTIONS}/fig_5_latent.rst", "5 Experiments",
            {"figure": VALIDATION_FIGURE_NUMBERS[(kind, loss)], "model": f"{kind}, {loss} loss"}, "Latent models",
        ))  # fmt: skip
    return {"curves": curves}


# ------------------------------------------- SAC training curves: Fig. 5.6, 5.9-5.12, 5.14-5.15


@dataclass(frozen=True)
class Comparison:
    """A figure of SAC variants against the baseline (training curves, a column per N)."""

    stem: str
    number: str
    caption: str
    variants: tuple[str, ...]
    title: str


TRAINING_COMPARISONS = (
    Comparison("fig_5_9_sac_vae", "Fig. 5.9-5.11", "fig_5_9.rst", ("latent_2", "latent_4", "latent_8"),
               "SAC + VAE decoder (distance loss), latent dim 2 / 4 / 8, against the baseline"),
    Comparison("fig_5_12_sac_vae_imitation", "Fig. 5.12", "fig_5_12.rst", ("latent_imitation_4",),
               "SAC + VAE decoder (distance + imitation loss), latent dim 4, against the baseline"),
    Comparison("fig_5_14_sac_super_distance", "Fig. 5.14", "fig_5_14.rst", ("super_distance",),
               "SAC + supervised regressor (distance loss), against the baseline"),
    Comparison("fig_5_15_sac_super_imitation", "Fig. 5.15", "fig_5_15.rst", ("super_imitation",),
               "SAC + supervised regressor (distance + imitation loss), against the baseline"),
    # not in the thesis (docs/findings.md)
    Comparison("fig_sac_relabelling", "Relabelling", "fig_sac_relabelling.rst",
               ("baseline_her", "baseline_her_gamma0", "baseline_her_gamma05", "baseline_her_gamma0_entropy_auto",
                "latent_4_her"),
               "SAC with goal relabelling (HER), against the baseline"),
    Comparison("fig_sac_ablations", "Ablations", "fig_sac_ablations.rst",
               ("baseline_thesis_done", "baseline_mean_acting", "baseline_gamma0", "baseline_gamma05",
                "baseline_gamma09", "baseline_entropy_auto"),
               "the thesis code's defects, the discount and the target entropy, against the baseline"),
    Comparison("fig_sac_critic_features", "Critic features", "fig_sac_critic_features.rst",
               ("baseline_her_gamma0", "baseline_her_gamma0_kinematic", "baseline_her_gamma0_learned",
                "baseline_her_gamma0_learned_angles"),
               "the next end effector as a critic feature"),
)  # fmt: skip


def training_x(config: Config) -> str:
    """The training curves' x axis: env steps when the config budgets runs by env steps, else episodes."""
    sac = config["sac"]
    budgets = [sac["hyperparameters"], *(sac.get("by_n_joints") or {}).values()]
    return "env_steps" if any(b.get("max_env_steps") for b in budgets) else "episode"


def training(config: Config) -> Family:
    """Fig. 5.6 per variant (a curve per N) and the comparisons whose variants the config runs (at least
    one of them; a column per N, a curve per variant and the baseline); every curve over all SAC seeds."""
    files, seeds, x = _files(config), config["sac"]["seeds"], training_x(config)

    def seeds_of(variant: str, n: int) -> list[str]:
        return [files.history(variant, n, s) for s in seeds]

    curves = []
    for variant in config["sac"]["variants"]:
        groups: dict[str, list[str]] = {}
        for n in grid.sac_n_joints(config, variant):
            groups.setdefault(f"N = {n}", []).extend(seeds_of(variant, n))
        curves.append(Figure(
            _spec("training-curves", f"{_figures(config)}/fig_5_6_training_{variant}.png", groups=groups, x=x,
                  title=f"SAC {_label(variant)}"),
            f"{CAPTIONS}/fig_5_6.rst", "5 Experiments", {"figure": "Fig. 5.6", "variants": variant},
            "SAC training curves",
        ))  # fmt: skip
    comparisons, solved_curves = [], []
    for comparison in TRAINING_COMPARISONS:
        compared = [v for v in comparison.variants if v in config["sac"]["variants"]]
        if not compared:
            continue
        panels: dict[str, dict[str, list[str]]] = {}
        for n in sorted({n for v in compared for n in grid.sac_n_joints(config, v)}):
            for v in grid.variants_at(config, n, ["baseline", *compared]):
                panels.setdefault(f"N = {n}", {}).setdefault(_label(v), []).extend(seeds_of(v, n))
        comparisons.append(Figure(
            _spec("training-comparison", f"{_figures(config)}/{comparison.stem}.png", panels=panels, x=x,
                  title=f"{comparison.number}: {comparison.title}"),
            f"{CAPTIONS}/{comparison.caption}", "5 Experiments",
            {"figure": comparison.number, "variants": ", ".join(comparison.variants)}, "SAC training curves",
        ))  # fmt: skip
        if curve := grid.learning_curve(config):  # the histories hold grid evaluations
            every, size = curve["every"], curve["grid_size"]
            solved_curves.append(Figure(
                _spec("solved-ratio-curves", f"{_figures(config)}/{comparison.stem}_solved_ratio.png", panels=panels,
                      title=f"{comparison.number}: solved ratio on the {size} x {size} grid, evaluated every "
                            f"{every:,} env steps: {comparison.title}"),
                f"{CAPTIONS}/fig_solved_ratio_curves.rst", "5 Experiments",
                {"figure": f"{comparison.number}, solved ratio", "variants": ", ".join(comparison.variants)},
                "SAC learning curves",
            ))  # fmt: skip
    return {"curves": curves, "comparisons": comparisons, "solved_curves": solved_curves}


# ------------------------------------------------- visited joint angles: Fig. 6.2 and 5.13

# Fig. 5.13: baseline, a VAE actor trained on the distance loss (latent dim 4, Table 9.3's
# actor latent dim) and the one trained on distance + imitation.
FIG_5_13_VARIANTS = ("baseline", "latent_4", "latent_imitation_4")


def angles(config: Config) -> Family:
    """Fig. 6.2 (every variant) and 5.13 (baseline vs VAE actors, where two of them train) per N >= 2
    (a (q0, q1) histogram needs two joints); a panel per variant, its states over all SAC seeds."""
    files, seeds = _files(config), config["sac"]["seeds"]

    def panels(n: int, variants) -> dict[str, list[str]]:
        groups: dict[str, list[str]] = {}
        for v in grid.variants_at(config, n, variants):
            groups.setdefault(_label(v), []).extend(files.visited_angles(v, n, s) for s in seeds)
        return groups

    ns = [n for n in grid.sac_variant_n_joints(config) if n >= 2]
    all_variants = [
        Figure(
            _spec(
                "angle-histograms",
                f"{_figures(config)}/fig_6_2_angles_N{n}.png",
                groups=panels(n, None),
                title=f"Fig. 6.2: joint angles (q0, q1) of visited states, N = {n}",
            ),
            f"{CAPTIONS}/fig_6_2.rst",
            "6 Evaluation",
            {"figure": "Fig. 6.2", "N": str(n)},
            "Visited joint angles",
        )
        for n in ns
    ]
    latent = [
        Figure(
            _spec(
                "angle-histograms",
                f"{_figures(config)}/fig_5_13_angles_N{n}.png",
                groups=panels(n, FIG_5_13_VARIANTS),
                title=f"Fig. 5.13: joint angles (q0, q1), baseline vs VAE actors, N = {n}",
            ),
            f"{CAPTIONS}/fig_5_13.rst",
            "5 Experiments",
            {"figure": "Fig. 5.13", "N": str(n)},
            "Visited joint angles",
        )
        for n in ns
        if len(grid.variants_at(config, n, FIG_5_13_VARIANTS)) >= 2
    ]
    return {"all_variants": all_variants, "latent": latent}


# -------------------------------------------- every (variant, N): Fig. 5.7, 5.8, 6.3, 6.4, 9.1


@dataclass(frozen=True)
class PolicyPanel:
    """A figure drawn for every (variant, N): its file stem, kind and place in the report."""

    stem: str
    kind: str
    number: str
    caption: str
    category: str
    subcategory: str


POLICY_PANELS = {
    "inference": PolicyPanel("fig_5_7_inference", "inference", "Fig. 5.7", "fig_5_7.rst", "5 Experiments",
                             "SAC inference"),
    "distance": PolicyPanel("fig_5_8_distance", "distance-per-step", "Fig. 5.8", "fig_5_8.rst", "5 Experiments",
                            "SAC inference"),
    "min_distance": PolicyPanel("fig_6_3_min_distance", "min-distance", "Fig. 6.3", "fig_6_3.rst", "6 Evaluation",
                                "Grid maps"),
    "steps": PolicyPanel("fig_6_4_steps", "steps-needed", "Fig. 6.4", "fig_6_4.rst", "6 Evaluation", "Grid maps"),
    "alpha_loss": PolicyPanel("fig_9_1_alpha_loss", "alpha-loss", "Fig. 9.1", "fig_9_1.rst", "9 Appendix",
                              "Temperature loss"),
}  # fmt: skip


def policy_panels(config: Config) -> Family:
    """Per (variant, N): Fig. 5.7 and 5.8 (the first seed's inference episode), 6.3 and 6.4 (grid maps
    over all SAC seeds) and 9.1 (the temperature loss, a line per seed)."""
    files, env, seeds = _files(config), config["env"], config["sac"]["seeds"]
    family: Family = {name: [] for name in POLICY_PANELS}
    for v, n in grid.sac_cells(config):
        evaluations = [files.evaluation(v, n, s) for s in seeds]
        trajectory = files.trajectory(v, n, seeds[0])
        title = f"SAC {_label(v)}, N = {n}"
        fields: dict[str, dict[str, Any]] = {
            "inference": {"trajectory": trajectory, "segment_length": float(env["segment_length"]),
                          "title": f"{title} (seed {seeds[0]})"},
            "distance": {"trajectory": trajectory, "epsilon": float(env["epsilon"]),
                         "title": f"{title} (seed {seeds[0]})"},
            "min_distance": {"evaluations": evaluations},
            "steps": {"evaluations": evaluations},
            "alpha_loss": {"histories": [files.history(v, n, s) for s in seeds], "title": title},
        }  # fmt: skip
        for name, panel in POLICY_PANELS.items():
            family[name].append(Figure(
                _spec(panel.kind, f"{_figures(config)}/{panel.stem}_{v}_N{n}.png", **fields[name]),
                f"{CAPTIONS}/{panel.caption}", panel.category, {"figure": panel.number, "variant": v, "N": str(n)},
                f"{panel.subcategory}: {v}",
            ))  # fmt: skip
    return family


# ----------------------------------------------------------------------- what is built


def families(config: Config) -> list[Family]:
    """Every family of figures the config asks for (each a figure rule's), in the rules' order."""
    return [
        classical(config),
        *(solver_maps(config, solver) for solver in config["solvers"]["variants"]),
        validation_curves(config),
        training(config),
        angles(config),
        policy_panels(config),
    ]


def all_figures(config: Config) -> list[str]:
    """Every figure the config asks for except the summary (which is drawn from Table 6.1)."""
    return [figure.path for family in families(config) for figure in figures_of(family)]


def published_figures(config: Config) -> list[str]:
    """The figures a config's results archive keeps for its page (ikrl.archive): the summary, the training
    comparisons against the baseline (and their solved-ratio curves) and the latent models' validation curves."""
    training_family = training(config)
    chosen = [*training_family["comparisons"], *training_family["solved_curves"], *validation_curves(config)["curves"]]
    return [summary_figure(config), *(figure.path for figure in chosen)]


def report_tables(config: Config) -> list[str]:
    """The other tables the main target brings along, for the stages the config runs."""
    reports = ReportFiles(config["name"])
    latent = [reports.table_5_1] if config["latent"]["experiments"] else []
    sac = [reports.table_5_2] if config["sac"]["variants"] else []
    return [*latent, *sac]
