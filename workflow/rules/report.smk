# What people look at: reports/table_6_1.csv, reports/figures/*.png and the HTML report
# (`snakemake --report reports/report.html`). Asking for the table builds every figure too, so the
# one main command yields the report; the summary figure is drawn from the table in its job.
#
# Figure rules draw many figures in one job (`ikrl figure batch --spec ...`, specs built in
# report_common.smk from the rule's own input and output): one per solver for every N, one for
# each family of the rest (the per-policy figures of every (variant, N) are one family).


# Tables and figures take seconds and little memory: on a cluster they run beside Snakemake on the
# login node instead of waiting in the queue (no effect when running locally).
localrules:
    table_6_1,
    table_5_1,
    table_5_2,
    figure_classical,
    figure_solver_maps,
    figure_validation_curves,
    figure_training,
    figure_angles,
    figure_policy_panels,


rule table_6_1:
    input:
        evaluations=table_evaluations(),
        figures=report_figures(),
        tables=report_tables(),
    output:
        table=report(
            "reports/table_6_1.csv",
            caption="../report/table_6_1.rst",
            category="6 Evaluation",
            subcategory="Tables",
            labels={"table": "Table 6.1"},
        ),
        # drawn from the table in the same job: it is the table, as a picture
        summary=report(
            SUMMARY_FIGURE,
            caption="../report/fig_summary.rst",
            category="0 Summary",
            labels={"figure": "solved ratio vs N (not in the thesis)"},
        ),
    log:
        f"{LOGS}/table_6_1.log",
    benchmark:
        f"{BENCH}/table_6_1.tsv"
    params:
        job=job("table_6_1"),
        config_name=CONFIG_NAME,
        confidence=config["stats"]["confidence"],
        n_resamples=config["stats"]["n_resamples"],
        seed=config["stats"]["seed"],
        confidence_percent=round(100 * config["stats"]["confidence"]),
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl table-6-1 --evaluations {input.evaluations} --config-name {params.config_name}"
        " --confidence {params.confidence} --n-resamples {params.n_resamples} --seed {params.seed}"
        " --summary-figure {output.summary}"
        " --summary-title 'Solved ratio vs N (config {params.config_name}); error bars: {params.confidence_percent} % CI over seeds'"
        " --out {output.table} --job {params.job:q} > {log} 2>&1"


rule figure_classical:
    input:
        runtime=f"{RESULTS}/solvers/ccd/runtime.csv",
        grids=[f"{RESULTS}/solvers/ccd/N{n}_grid.csv" for n in ccd_sweep_n_joints()],
    output:
        runtime=report(
            f"{FIGURES}/fig_4_6_ccd_runtime.png",
            caption="../report/fig_4_6.rst",
            category="4 Method",
            subcategory="CCD and datasets",
            labels={"figure": "Fig. 4.6", "N": "all"},
        ),
        trajectories=[
            report(
                f"{FIGURES}/fig_3_11_ccd_trajectory_N{n}.png",
                caption="../report/fig_3_11.rst",
                category="3 Inverse kinematics",
                labels={"figure": "Fig. 3.11", "N": str(n)},
            )
            for n in config["figures"]["trajectory_n_joints"]
        ],
        sweeps=[
            report(
                f"{FIGURES}/fig_6_1_ccd_sweeps_N{n}.png",
                caption="../report/fig_6_1.rst",
                category="3 Inverse kinematics",
                labels={"figure": "Fig. 3.12 / 6.1", "N": str(n)},
            )
            for n in ccd_sweep_n_joints()
        ],
        datasets=[
            report(
                path,
                caption=caption,
                category="4 Method",
                subcategory="CCD and datasets",
                labels={"figure": number, "N": "2" if number == "Fig. 4.5" else "all"},
            )
            for path, caption, number in dataset_figures()
        ],
    log:
        f"{LOGS}/figure_classical.log",
    benchmark:
        f"{BENCH}/figure_classical.tsv"
    params:
        job=job("figure_classical"),
        specs=classical_specs,
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure batch {params.specs} --job {params.job:q} > {log} 2>&1"


rule figure_solver_maps:
    input:
        solver_map_inputs,
    output:
        min_distance=solver_map_outputs("fig_6_3_min_distance", "../report/fig_6_3.rst"),
        steps=solver_map_outputs("fig_6_4_steps", "../report/fig_6_4.rst"),
    log:
        f"{LOGS}/figure_solver_maps/{{solver}}.log",
    benchmark:
        f"{BENCH}/figure_solver_maps/{{solver}}.tsv"
    params:
        job=job("figure_solver_maps"),
        specs=solver_map_specs,
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure batch {params.specs} --job {params.job:q} > {log} 2>&1"


rule figure_validation_curves:
    input:
        all_validation_histories(),
    output:
        curves=[
            report(
                validation_figure(kind, loss),
                caption="../report/fig_5_latent.rst",
                category="5 Experiments",
                subcategory="Latent models",
                labels={"figure": VALIDATION_FIGURE_NUMBERS[(kind, loss)], "model": f"{kind}, {loss} loss"},
            )
            for kind, loss in latent_kinds_and_losses()
        ],
    log:
        f"{LOGS}/figure_validation_curves.log",
    benchmark:
        f"{BENCH}/figure_validation_curves.tsv"
    params:
        job=job("figure_validation_curves"),
        specs=validation_specs,
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure batch {params.specs} --job {params.job:q} > {log} 2>&1"


rule figure_training:
    input:
        all_histories(),
    output:
        curves=[
            report(
                training_figure(v),
                caption="../report/fig_5_6.rst",
                category="5 Experiments",
                subcategory="SAC training curves",
                labels={"figure": "Fig. 5.6", "variants": v},
            )
            for v in sac_variants()
        ],
        comparisons=training_comparison_outputs(),
    log:
        f"{LOGS}/figure_training.log",
    benchmark:
        f"{BENCH}/figure_training.tsv"
    params:
        job=job("figure_training"),
        specs=training_specs,
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure batch {params.specs} --job {params.job:q} > {log} 2>&1"


rule figure_angles:
    input:
        all_angle_files(),
    output:
        all_variants=[
            report(
                f"{FIGURES}/fig_6_2_angles_N{n}.png",
                caption="../report/fig_6_2.rst",
                category="6 Evaluation",
                subcategory="Visited joint angles",
                labels={"figure": "Fig. 6.2", "N": str(n)},
            )
            for n in angle_n_joints()
        ],
        latent=[
            report(
                f"{FIGURES}/fig_5_13_angles_N{n}.png",
                caption="../report/fig_5_13.rst",
                category="5 Experiments",
                subcategory="Visited joint angles",
                labels={"figure": "Fig. 5.13", "N": str(n)},
            )
            for n in angle_5_13_n_joints()
        ],
    log:
        f"{LOGS}/figure_angles.log",
    benchmark:
        f"{BENCH}/figure_angles.tsv"
    params:
        job=job("figure_angles"),
        specs=angle_specs,
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure batch {params.specs} --job {params.job:q} > {log} 2>&1"


rule figure_policy_panels:
    input:
        **policy_panel_inputs(),
    output:
        **{name: policy_panel_outputs(name) for name in POLICY_PANELS},
    log:
        f"{LOGS}/figure_policy_panels.log",
    benchmark:
        f"{BENCH}/figure_policy_panels.tsv"
    params:
        job=job("figure_policy_panels"),
        specs=policy_panel_specs,
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure batch {params.specs} --job {params.job:q} > {log} 2>&1"


rule table_5_2:
    input:
        histories=[history_file(v, n, s) for v, n, s in sac_runs()],
    output:
        report(
            "reports/table_5_2.csv",
            caption="../report/table_5_2.rst",
            category="5 Experiments",
            subcategory="Tables",
            labels={"table": "Table 5.2"},
        ),
    log:
        f"{LOGS}/table_5_2.log",
    benchmark:
        f"{BENCH}/table_5_2.tsv"
    params:
        job=job("table_5_2"),
        config_name=CONFIG_NAME,
        last_episodes=config["sac"]["log_prob_last_episodes"],
        confidence=config["stats"]["confidence"],
        n_resamples=config["stats"]["n_resamples"],
        seed=config["stats"]["seed"],
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl table-5-2 --histories {input.histories} --config-name {params.config_name}"
        " --last-episodes {params.last_episodes} --confidence {params.confidence}"
        " --n-resamples {params.n_resamples} --seed {params.seed}"
        " --out {output} --job {params.job:q} > {log} 2>&1"


rule table_5_1:
    input:
        latent_best_checkpoints(),
    output:
        report(
            "reports/table_5_1.csv",
            caption="../report/table_5_1.rst",
            category="5 Experiments",
            subcategory="Tables",
            labels={"table": "Table 5.1"},
        ),
    log:
        f"{LOGS}/table_5_1.log",
    benchmark:
        f"{BENCH}/table_5_1.tsv"
    params:
        job=job("table_5_1"),
        config_name=CONFIG_NAME,
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl table-5-1 --checkpoints {input} --config-name {params.config_name}"
        " --out {output} --job {params.job:q} > {log} 2>&1"
