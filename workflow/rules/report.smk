# What people look at: reports/<config name>/table_*.csv, reports/<config name>/figures/*.png and the HTML
# report (`snakemake --report reports/<config name>/report.html --configfile F`). Asking for the table builds every figure too,
# so the one main command yields the report; the summary figure is drawn from the table in its job.
# reports/table_6_1.csv, the main target, is a copy of the Table 6.1 of the config that built it last.
#
# Figure rules draw many figures in one job: one per solver for every N, one for each family of the
# rest (the per-policy figures of every (variant, N) are one family). Which figures a config asks for,
# their paths, inputs and what each plots are ikrl.figure_catalogue's; a rule passes its figures'
# specs to `ikrl figure batch --spec-file` as a JSON file that figure_catalogue.spec_file writes and
# names by its content (the JSON itself on the command line would pass the shell's 128 KiB limit at
# thesis size). The families and figure_outputs are in common.smk.


# Tables and figures take seconds and little memory: on a cluster they run beside Snakemake on the
# login node instead of waiting in the queue (no effect when running locally).
localrules:
    latest_table_6_1,
    table_6_1,
    table_5_1,
    table_5_2,
    figure_classical,
    figure_solver_maps,
    figure_validation_curves,
    figure_training,
    figure_angles,
    figure_policy_panels,


# The main target, `snakemake --cores 2 reports/table_6_1.csv [--configfile F]`: the config's own table copied
# to the shared name. Its params name the config, so asking for it under another config copies that one's.
rule latest_table_6_1:
    input:
        REPORTS.table_6_1,
    output:
        paths.TABLE_6_1,
    log:
        f"{LOGS}/latest_table_6_1.log",
    conda:
        "../envs/ikrl.yaml"
    params:
        config_name=CONFIG_NAME,
    shell:
        "(cp {input} {output}.partial && mv {output}.partial {output}) > {log} 2>&1"


rule table_6_1:
    input:
        evaluations=table_evaluations(),
        figures=figure_catalogue.all_figures(config),
        tables=figure_catalogue.report_tables(config),
    output:
        table=report(
            REPORTS.table_6_1,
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
    conda:
        "../envs/ikrl.yaml"
    params:
        job=job("table_6_1"),
        config_name=CONFIG_NAME,
        confidence=config["stats"]["confidence"],
        n_resamples=config["stats"]["n_resamples"],
        seed=config["stats"]["seed"],
        confidence_percent=round(100 * config["stats"]["confidence"]),
    shell:
        "ikrl table-6-1 --evaluations {input.evaluations} --config-name {params.config_name}"
        " --confidence {params.confidence} --n-resamples {params.n_resamples} --seed {params.seed}"
        " --summary-figure {output.summary}"
        " --summary-title 'Solved ratio vs N (config {params.config_name}); error bars: {params.confidence_percent} % CI over seeds'"
        " --out {output.table} --job {params.job:q} > {log} 2>&1"


rule figure_classical:
    input:
        figure_catalogue.input_files(CLASSICAL),
    output:
        **figure_outputs(CLASSICAL),
    log:
        f"{LOGS}/figure_classical.log",
    benchmark:
        f"{BENCH}/figure_classical.tsv"
    conda:
        "../envs/ikrl.yaml"
    params:
        job=job("figure_classical"),
        spec_file=lambda w: figure_catalogue.spec_file(CLASSICAL, "classical", config),
    shell:
        "ikrl figure batch --spec-file {params.spec_file:q} --job {params.job:q} > {log} 2>&1"


rule figure_solver_maps:
    input:
        lambda w: figure_catalogue.input_files(figure_catalogue.solver_maps(config, w.solver)),
    output:
        **figure_outputs(SOLVER_MAPS),
    log:
        f"{LOGS}/figure_solver_maps/{{solver}}.log",
    benchmark:
        f"{BENCH}/figure_solver_maps/{{solver}}.tsv"
    conda:
        "../envs/ikrl.yaml"
    params:
        job=job("figure_solver_maps"),
        spec_file=lambda w: figure_catalogue.spec_file(
            figure_catalogue.solver_maps(config, w.solver), f"solver_maps_{w.solver}", config
        ),
    shell:
        "ikrl figure batch --spec-file {params.spec_file:q} --job {params.job:q} > {log} 2>&1"


rule figure_validation_curves:
    input:
        figure_catalogue.input_files(VALIDATION_CURVES),
    output:
        **figure_outputs(VALIDATION_CURVES),
    log:
        f"{LOGS}/figure_validation_curves.log",
    benchmark:
        f"{BENCH}/figure_validation_curves.tsv"
    conda:
        "../envs/ikrl.yaml"
    params:
        job=job("figure_validation_curves"),
        spec_file=lambda w: figure_catalogue.spec_file(VALIDATION_CURVES, "validation_curves", config),
    shell:
        "ikrl figure batch --spec-file {params.spec_file:q} --job {params.job:q} > {log} 2>&1"


rule figure_training:
    input:
        figure_catalogue.input_files(TRAINING),
    output:
        **figure_outputs(TRAINING),
    log:
        f"{LOGS}/figure_training.log",
    benchmark:
        f"{BENCH}/figure_training.tsv"
    conda:
        "../envs/ikrl.yaml"
    params:
        job=job("figure_training"),
        spec_file=lambda w: figure_catalogue.spec_file(TRAINING, "training", config),
    shell:
        "ikrl figure batch --spec-file {params.spec_file:q} --job {params.job:q} > {log} 2>&1"


rule figure_angles:
    input:
        figure_catalogue.input_files(ANGLES),
    output:
        **figure_outputs(ANGLES),
    log:
        f"{LOGS}/figure_angles.log",
    benchmark:
        f"{BENCH}/figure_angles.tsv"
    conda:
        "../envs/ikrl.yaml"
    params:
        job=job("figure_angles"),
        spec_file=lambda w: figure_catalogue.spec_file(ANGLES, "angles", config),
    shell:
        "ikrl figure batch --spec-file {params.spec_file:q} --job {params.job:q} > {log} 2>&1"


rule figure_policy_panels:
    input:
        figure_catalogue.input_files(POLICY_PANELS),
    output:
        **figure_outputs(POLICY_PANELS),
    log:
        f"{LOGS}/figure_policy_panels.log",
    benchmark:
        f"{BENCH}/figure_policy_panels.tsv"
    conda:
        "../envs/ikrl.yaml"
    params:
        job=job("figure_policy_panels"),
        spec_file=lambda w: figure_catalogue.spec_file(POLICY_PANELS, "policy_panels", config),
    shell:
        "ikrl figure batch --spec-file {params.spec_file:q} --job {params.job:q} > {log} 2>&1"


rule table_5_2:
    input:
        histories=[history_file(v, n, s) for v, n, s in sac_runs()],
    output:
        report(
            REPORTS.table_5_2,
            caption="../report/table_5_2.rst",
            category="5 Experiments",
            subcategory="Tables",
            labels={"table": "Table 5.2"},
        ),
    log:
        f"{LOGS}/table_5_2.log",
    benchmark:
        f"{BENCH}/table_5_2.tsv"
    conda:
        "../envs/ikrl.yaml"
    params:
        job=job("table_5_2"),
        config_name=CONFIG_NAME,
        last_episodes=config["sac"]["log_prob_last_episodes"],
        confidence=config["stats"]["confidence"],
        n_resamples=config["stats"]["n_resamples"],
        seed=config["stats"]["seed"],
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
            REPORTS.table_5_1,
            caption="../report/table_5_1.rst",
            category="5 Experiments",
            subcategory="Tables",
            labels={"table": "Table 5.1"},
        ),
    log:
        f"{LOGS}/table_5_1.log",
    benchmark:
        f"{BENCH}/table_5_1.tsv"
    conda:
        "../envs/ikrl.yaml"
    params:
        job=job("table_5_1"),
        config_name=CONFIG_NAME,
    shell:
        "ikrl table-5-1 --checkpoints {input} --config-name {params.config_name}"
        " --out {output} --job {params.job:q} > {log} 2>&1"


# The results archive (ikrl.archive): `snakemake --cores 2 publish --configfile F` writes
# docs/results/<config name>/ from this run: its tables, per_seed.csv, job_times.csv, run.json, the
# figures its page embeds and the analyses of its policies (rule analyses). The folder is committed; `ikrl check-archive` recomputes its Table 6.1.
localrules:
    publish,


rule publish:
    input:
        tables=[REPORTS.table_6_1, *figure_catalogue.report_tables(config)],
        robustness=[REPORTS.robustness] if sac_runs() else [],
        evaluations=table_evaluations(),
        histories=[history_file(v, n, s) for v, n, s in sac_runs()],
        figures=figure_catalogue.published_figures(config),
        analyses=[REPORTS.analysis(*cell) for cell in grid.analysis_cells(config)],
        latent=latent_best_checkpoints(),
    output:
        directory(f"docs/results/{CONFIG_NAME}"),
    log:
        f"{LOGS}/publish.log",
    conda:
        "../envs/ikrl.yaml"
    params:
        job=job("publish"),
        config_name=CONFIG_NAME,
        benchmarks=BENCH,
        confidence=config["stats"]["confidence"],
        n_resamples=config["stats"]["n_resamples"],
        seed=config["stats"]["seed"],
    shell:
        "ikrl publish --config-name {params.config_name} --tables {input.tables} {input.robustness}"
        " --evaluations {input.evaluations}"
        " --histories {input.histories} --figures {input.figures} --analyses {input.analyses}"
        " --latent-checkpoints {input.latent}"
        " --benchmarks {params.benchmarks}"
        " --confidence {params.confidence} --n-resamples {params.n_resamples} --seed {params.seed}"
        " --out {output} --job {params.job:q} > {log} 2>&1"
