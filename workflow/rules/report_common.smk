# Helpers of the report rules: which figures the config asks for, what each one plots, and the
# `ikrl figure batch --spec ...` flags that draw a rule's figures in one process (one job,
# one MLflow run, one start-up of Python + matplotlib for many figures).

import shlex


def _spec(kind, *flags):
    """One `--spec "KIND FLAGS..."` of `ikrl figure batch` (flags shell-quoted inside)."""
    text = shlex.join([kind, *map(str, flags)])
    if any(c in text for c in '"$`\\'):
        return f"--spec {shlex.quote(text)}"
    return f'--spec "{text}"'


def _label(variant):
    return POLICY_VARIANTS[variant].label if variant in POLICY_VARIANTS else variant


def _group(label, files):
    """The LABEL=FILE,FILE value of a `--group` flag."""
    return f"{label}={','.join(files)}"


# ------------------------------------------------------------------ which runs the config has


def sac_variants():
    return list(config["sac"]["variants"])


def sac_variant_n_joints():
    """Every N some configured SAC variant trains on, sorted."""
    return sorted({n for v in sac_variants() for n in sac_n_joints(v)})


def variants_at(n_joints, variants=None):
    """The configured SAC variants (of `variants`, in their order) that train at N = n_joints."""
    chosen = sac_variants() if variants is None else [v for v in variants if v in sac_variants()]
    return [v for v in chosen if int(n_joints) in sac_n_joints(v)]


def policy_runs():
    """Every (variant, N) a policy is trained and evaluated for."""
    return [(v, n) for v in sac_variants() for n in sac_n_joints(v)]


def training_x():
    """Fig. 5.6 family x axis: env steps when the config budgets runs by env steps, else episodes."""
    sac = config["sac"]
    budgets = [sac["hyperparameters"], *sac["by_n_joints"].values()]
    return "env_steps" if any(b.get("max_env_steps") for b in budgets) else "episode"


# -------------------------------------------- every (variant, N): Fig. 5.7, 5.8, 6.3, 6.4, 9.1

# output name: (file stem, figure number, caption, report category, subcategory prefix)
POLICY_PANELS = {
    "inference": ("fig_5_7_inference", "Fig. 5.7", "../report/fig_5_7.rst", "5 Experiments", "SAC inference"),
    "distance": ("fig_5_8_distance", "Fig. 5.8", "../report/fig_5_8.rst", "5 Experiments", "SAC inference"),
    "min_distance": ("fig_6_3_min_distance", "Fig. 6.3", "../report/fig_6_3.rst", "6 Evaluation", "Grid maps"),
    "steps": ("fig_6_4_steps", "Fig. 6.4", "../report/fig_6_4.rst", "6 Evaluation", "Grid maps"),
    "alpha_loss": ("fig_9_1_alpha_loss", "Fig. 9.1", "../report/fig_9_1.rst", "9 Appendix", "Temperature loss"),
}  # fmt: skip


def policy_figure(name, variant, n_joints):
    return f"{FIGURES}/{POLICY_PANELS[name][0]}_{variant}_N{n_joints}.png"


def policy_panel_outputs(name):
    """A report item per (variant, N) of panel `name`, in policy_runs() order."""
    _, number, caption, category, subcategory = POLICY_PANELS[name]
    items = [report(policy_figure(name, v, n), caption=caption, category=category, subcategory=f"{subcategory}: {v}",
                    labels={"figure": number, "variant": v, "N": str(n)})
             for v, n in policy_runs()]  # fmt: skip
    return items


def _policy_run_files(variant, n_joints):
    """(evaluations over seeds, histories over seeds, the first seed's trajectory) of one (variant, N)."""
    seeds = config["sac"]["seeds"]
    return (
        [evaluation_file(variant, n_joints, s) for s in seeds],
        [history_file(variant, n_joints, s) for s in seeds],
        trajectory_file(variant, n_joints, seeds[0]),
    )


def policy_panel_inputs():
    files = [_policy_run_files(v, n) for v, n in policy_runs()]
    return {
        "evaluations": [path for evaluations, _, _ in files for path in evaluations],
        "histories": [path for _, histories, _ in files for path in histories],
        "trajectories": [trajectory for _, _, trajectory in files],
    }


def policy_panel_specs(wildcards, output):
    """Fig. 5.7, 5.8, 6.3, 6.4 and 9.1 of every (variant, N), written to the rule's own output.

    One job draws them all: each figure takes ~0.3 s, a job's start-up (Python, matplotlib,
    MLflow) ~4 s, and the table waits for every policy anyway."""
    first = config["sac"]["seeds"][0]
    specs = []
    for i, (variant, n) in enumerate(policy_runs()):
        evaluations, histories, trajectory = _policy_run_files(variant, n)
        title = f"SAC {_label(variant)}, N = {n}"
        specs += [
            _spec("inference", "--trajectory", trajectory, "--segment-length", config["env"]["segment_length"],
                  "--title", f"{title} (seed {first})", "--out", output.inference[i]),
            _spec("distance-per-step", "--trajectory", trajectory, "--epsilon", config["env"]["epsilon"],
                  "--title", f"{title} (seed {first})", "--out", output.distance[i]),
            _spec("min-distance", "--evaluations", *evaluations, "--out", output.min_distance[i]),
            _spec("steps-needed", "--evaluations", *evaluations, "--out", output.steps[i]),
            _spec("alpha-loss", "--histories", *histories, "--title", title, "--out", output.alpha_loss[i]),
        ]  # fmt: skip
    return " ".join(specs)


# ------------------------------------------------------- per solver, every N: Fig. 6.3, 6.4


def solver_figure(stem, solver, n_joints):
    return f"{FIGURES}/{stem}_{solver}_N{n_joints}.png"


def solver_map_outputs(stem, caption):
    """A report item per N of the solvers' figure `stem`, with the {solver} wildcard left open."""
    number = {"fig_6_3_min_distance": "Fig. 6.3", "fig_6_4_steps": "Fig. 6.4"}[stem]
    items = [report(f"{FIGURES}/{stem}_{{solver}}_N{n}.png", caption=caption, category="6 Evaluation",
                    subcategory="Grid maps: {solver}", labels={"figure": number, "variant": "{solver}", "N": str(n)})
             for n in config["solvers"]["n_joints"]]  # fmt: skip
    return items


def solver_map_inputs(wildcards):
    return [evaluation_file(wildcards.solver, n, 0) for n in config["solvers"]["n_joints"]]


def solver_map_specs(wildcards, input, output):
    specs = []
    for evaluation, min_distance, steps in zip(input, output.min_distance, output.steps):
        specs += [
            _spec("min-distance", "--evaluations", evaluation, "--out", min_distance),
            _spec("steps-needed", "--evaluations", evaluation, "--out", steps),
        ]
    return " ".join(specs)


# ------------------------------------------------ classical IK and datasets: Fig. 3.11-4.6, 6.1


def ccd_sweep_n_joints():
    """Fig. 3.12 / 6.1 needs CCD among the configured solvers."""
    return list(config["solvers"]["n_joints"]) if "ccd" in config["solvers"]["variants"] else []


def dataset_figures():
    """(path, caption, figure number) of Fig. 4.4 and 4.5, drawn when the config trains latent models."""
    if not config["latent"]["experiments"]:
        return []
    return [
        (f"{FIGURES}/fig_4_4_uniform_end_effectors.png", "../report/fig_4_4.rst", "Fig. 4.4"),
        (f"{FIGURES}/fig_4_5_ccd_angle_pairs.png", "../report/fig_4_5.rst", "Fig. 4.5"),
    ]


def classical_specs(wildcards, input, output):
    env, solvers = config["env"], config["solvers"]
    specs = [_spec("ccd-runtime", "--runtime", input.runtime, "--out", output.runtime)]
    for n, out in zip(config["figures"]["trajectory_n_joints"], output.trajectories):
        specs.append(
            _spec("ccd-trajectory", "--n-joints", n, "--budget-factor", solvers["budget_factor"],
                  "--segment-length", env["segment_length"], "--epsilon", env["epsilon"], "--out", out)
        )  # fmt: skip
    specs += [_spec("ccd-sweeps", "--grid", grid, "--out", out) for grid, out in zip(input.grids, output.sweeps)]
    seed = config["datasets"]["seed"]
    for out in output.datasets:
        if "uniform_end_effectors" in out:
            specs.append(_spec("uniform-ee", "--n-joints-list", 2, 5, 10, 15, 20, "--seed", seed, "--out", out))
        else:
            specs.append(
                _spec("ccd-angle-pairs", "--n-joints", 2, "--seed", seed,
                      "--title", "Joint angles of CCD solutions, N = 2", "--out", out)
            )  # fmt: skip
    return " ".join(specs)


# ------------------------------------------------------------ latent models: Fig. 5.1-5.5


def _latent_curves(kind, loss):
    """(N, latent dim, history files over seeds) of one (kind, loss) experiment."""
    seeds = config["latent"]["seeds"]
    return [
        (n, d, [latent_run_file(kind, loss, n, d, s, "history.csv") for s in seeds])
        for k, l, n, d in latent_groups()
        if (k, l) == (kind, loss)
    ]


def validation_histories(kind, loss):
    return [path for _, _, files in _latent_curves(kind, loss) for path in files]


def validation_figure(kind, loss):
    return f"{FIGURES}/fig_5_latent_{kind}_{loss}.png"


def all_validation_histories():
    return [path for kind, loss in latent_kinds_and_losses() for path in validation_histories(kind, loss)]


VALIDATION_FIGURE_NUMBERS = {
    ("vae", "distance"): "Fig. 5.1 / 5.2",
    ("vae", "imitation"): "Fig. 5.3",
    ("supervised", "distance"): "Fig. 5.4",
    ("supervised", "imitation"): "Fig. 5.5",
}


def validation_specs(wildcards, output):
    """Fig. 5.1-5.5: a panel per N, a curve per latent dim (or the regressor), per (kind, loss)."""
    specs = []
    for (kind, loss), out in zip(latent_kinds_and_losses(), output.curves):
        groups = [
            flag
            for n, d, files in _latent_curves(kind, loss)
            for flag in ("--group", _group(f"N = {n}::{f'latent {d}' if d else 'regressor'}", files))
        ]
        title = f"{kind} models, {loss} loss: validation distance (mean ± std over seeds)"
        specs.append(_spec("validation-curves", *groups, "--column", "val_distance", "--title", title, "--out", out))
    return " ".join(specs)


# ------------------------------------------- SAC training curves: Fig. 5.6, 5.9-5.12, 5.14-5.15

# (file stem, thesis figure numbers, caption, variants compared with the baseline, title)
TRAINING_COMPARISONS = [
    ("fig_5_9_sac_vae", "Fig. 5.9-5.11", "../report/fig_5_9.rst", ["latent_2", "latent_4", "latent_8"],
     "SAC + VAE decoder (distance loss), latent dim 2 / 4 / 8, against the baseline"),
    ("fig_5_12_sac_vae_imitation", "Fig. 5.12", "../report/fig_5_12.rst", ["latent_imitation_4"],
     "SAC + VAE decoder (distance + imitation loss), latent dim 4, against the baseline"),
    ("fig_5_14_sac_super_distance", "Fig. 5.14", "../report/fig_5_14.rst", ["super_distance"],
     "SAC + supervised regressor (distance loss), against the baseline"),
    ("fig_5_15_sac_super_imitation", "Fig. 5.15", "../report/fig_5_15.rst", ["super_imitation"],
     "SAC + supervised regressor (distance + imitation loss), against the baseline"),
    # not in the thesis (README, "Reproducing the thesis, and doing better")
    ("fig_sac_relabelling", "Relabelling", "../report/fig_sac_relabelling.rst",
     ["baseline_her", "baseline_her_gamma0", "latent_4_her"], "SAC with goal relabelling (HER), against the baseline"),
    ("fig_sac_ablations", "Ablations", "../report/fig_sac_ablations.rst",
     ["baseline_thesis_done", "baseline_mean_acting", "baseline_gamma0", "baseline_gamma05", "baseline_gamma09",
      "baseline_entropy_auto"], "the thesis code's defects, the discount and the target entropy, against the baseline"),
]  # fmt: skip


def training_figure(variant):
    return f"{FIGURES}/fig_5_6_training_{variant}.png"


def training_comparisons():
    """The comparison figures whose variants the config runs (at least one of them)."""
    return [c for c in TRAINING_COMPARISONS if any(v in sac_variants() for v in c[3])]


def training_comparison_outputs():
    items = [report(f"{FIGURES}/{stem}.png", caption=caption, category="5 Experiments",
                    subcategory="SAC training curves", labels={"figure": number, "variants": ", ".join(variants)})
             for stem, number, caption, variants, _ in training_comparisons()]  # fmt: skip
    return items


def all_histories():
    return [history_file(v, n, s) for v, n, s in sac_runs()]


def _history_group(variant, n_joints):
    return [history_file(variant, n_joints, s) for s in config["sac"]["seeds"]]


def training_specs(wildcards, output):
    x = training_x()
    specs = []
    for variant, out in zip(sac_variants(), output.curves):
        groups = [f for n in sac_n_joints(variant) for f in ("--group", _group(f"N = {n}", _history_group(variant, n)))]
        specs.append(_spec("training-curves", *groups, "--x", x, "--title", f"SAC {_label(variant)}", "--out", out))
    for (stem, number, _, variants, title), out in zip(training_comparisons(), output.comparisons):
        compared = [v for v in variants if v in sac_variants()]
        groups = []
        for n in sorted({n for v in compared for n in sac_n_joints(v)}):
            for v in variants_at(n, ["baseline", *compared]):
                groups += ["--group", _group(f"N = {n}::{_label(v)}", _history_group(v, n))]
        specs.append(_spec("training-comparison", *groups, "--x", x, "--title", f"{number}: {title}", "--out", out))
    return " ".join(specs)


# ------------------------------------------------- visited joint angles: Fig. 6.2 and 5.13

# Fig. 5.13: baseline, a VAE actor trained on the distance loss (latent dim 4, Table 9.3's
# actor latent dim) and the one trained on distance + imitation.
FIG_5_13_VARIANTS = ["baseline", "latent_4", "latent_imitation_4"]


def angle_n_joints():
    return [n for n in sac_variant_n_joints() if n >= 2]  # a (q0, q1) histogram needs two joints


def angle_5_13_n_joints():
    return [n for n in angle_n_joints() if len(variants_at(n, FIG_5_13_VARIANTS)) >= 2]


def all_angle_files():
    return [angles_file(v, n, s) for v, n, s in sac_runs() if n >= 2]


def _angle_groups(n_joints, variants):
    seeds = config["sac"]["seeds"]
    return [
        flag
        for v in variants_at(n_joints, variants)
        for flag in ("--group", _group(_label(v), [angles_file(v, n_joints, s) for s in seeds]))
    ]


def angle_specs(wildcards, output):
    specs = []
    for n, out in zip(angle_n_joints(), output.all_variants):
        title = f"Fig. 6.2: joint angles (q0, q1) of visited states, N = {n}"
        specs.append(_spec("angle-histograms", *_angle_groups(n, None), "--title", title, "--out", out))
    for n, out in zip(angle_5_13_n_joints(), output.latent):
        title = f"Fig. 5.13: joint angles (q0, q1), baseline vs VAE actors, N = {n}"
        specs.append(_spec("angle-histograms", *_angle_groups(n, FIG_5_13_VARIANTS), "--title", title, "--out", out))
    return " ".join(specs)


# ----------------------------------------------------------------------- what is built


SUMMARY_FIGURE = f"{FIGURES}/fig_summary_solved_ratio.png"


def report_tables():
    """The other tables the main target brings along, for the stages the config runs."""
    latent = ["reports/table_5_1.csv"] if config["latent"]["experiments"] else []
    sac = ["reports/table_5_2.csv"] if config["sac"]["variants"] else []
    return [*latent, *sac]


def report_figures():
    """Every figure the config asks for except the summary (which is drawn from Table 6.1)."""
    solvers = config["solvers"]
    figures = [f"{FIGURES}/fig_4_6_ccd_runtime.png"]
    figures += [f"{FIGURES}/fig_3_11_ccd_trajectory_N{n}.png" for n in config["figures"]["trajectory_n_joints"]]
    figures += [f"{FIGURES}/fig_6_1_ccd_sweeps_N{n}.png" for n in ccd_sweep_n_joints()]
    figures += [path for path, _, _ in dataset_figures()]
    figures += [
        solver_figure(stem, solver, n)
        for stem in ("fig_6_3_min_distance", "fig_6_4_steps")
        for solver in solvers["variants"]
        for n in solvers["n_joints"]
    ]
    figures += [validation_figure(kind, loss) for kind, loss in latent_kinds_and_losses()]
    if sac_variants():
        figures += [training_figure(v) for v in sac_variants()]
        figures += [f"{FIGURES}/{c[0]}.png" for c in training_comparisons()]
        figures += [f"{FIGURES}/fig_6_2_angles_N{n}.png" for n in angle_n_joints()]
        figures += [f"{FIGURES}/fig_5_13_angles_N{n}.png" for n in angle_5_13_n_joints()]
    figures += [policy_figure(name, v, n) for v, n in policy_runs() for name in POLICY_PANELS]
    return figures
