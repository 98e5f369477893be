# Helpers of the report rules: which figures the config asks for and what each one plots.


def _group_flag(label, files):
    """One `--group 'LABEL=FILE,FILE'` flag of `ikrl figure`."""
    return f"--group '{label}={','.join(files)}'"


def training_groups(variant):
    """Fig. 5.6: a curve per N, over the config's seeds."""
    seeds = config["sac"]["seeds"]
    return " ".join(
        _group_flag(f"N = {n}", [history_file(variant, n, s) for s in seeds]) for n in config["sac"]["n_joints"]
    )


def angle_groups(n_joints):
    """Fig. 6.2: a panel per SAC variant, its seeds pooled."""
    seeds = config["sac"]["seeds"]
    return " ".join(
        _group_flag(v, [angles_file(v, n_joints, s) for s in seeds]) for v in config["sac"]["variants"]
    )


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


def validation_panels(kind, loss):
    """Fig. 5.1-5.5: a panel per N, a curve per latent dim (or the regressor)."""
    return " ".join(
        _group_flag(f"N = {n}::{f'latent {d}' if d else 'regressor'}", files)
        for n, d, files in _latent_curves(kind, loss)
    )


def report_tables():
    """The other tables the main target brings along, for the stages the config runs."""
    latent = ["reports/table_5_1.csv"] if config["latent"]["experiments"] else []
    sac = ["reports/table_5_2.csv"] if config["sac"]["variants"] else []
    return [*latent, *sac]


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
    if config["latent"]["experiments"]:
        figures += [f"{FIGURES}/fig_4_4_uniform_end_effectors.png", f"{FIGURES}/fig_4_5_ccd_angle_pairs.png"]
        figures += [f"{FIGURES}/fig_5_latent_{kind}_{loss}.png" for kind, loss in latent_kinds_and_losses()]
    sac = config["sac"]
    if sac["variants"]:
        figures += [f"{FIGURES}/fig_5_6_training_{v}.png" for v in sac["variants"]]
        figures += [f"{FIGURES}/fig_6_2_angles_N{n}.png" for n in sac["n_joints"] if n >= 2]
    for variant in sac["variants"]:
        for n in sac["n_joints"]:
            figures += [
                f"{FIGURES}/fig_5_7_inference_{variant}_N{n}.png",
                f"{FIGURES}/fig_5_8_distance_{variant}_N{n}.png",
                f"{FIGURES}/fig_6_3_min_distance_{variant}_N{n}.png",
                f"{FIGURES}/fig_6_4_steps_{variant}_N{n}.png",
                f"{FIGURES}/fig_9_1_alpha_loss_{variant}_N{n}.png",
            ]
    return figures
