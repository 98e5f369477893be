# What people look at: reports/table_6_1.csv and reports/figures/*.png.
# Asking for the table builds every figure too, so the one main command yields the report.


rule table_6_1:
    input:
        evaluations=solver_evaluations(),
        figures=report_figures(),
    output:
        report(
            "reports/table_6_1.csv",
            caption="../report/table_6_1.rst",
            category="6 Evaluation",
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
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl table-6-1 --evaluations {input.evaluations} --config-name {params.config_name}"
        " --confidence {params.confidence} --n-resamples {params.n_resamples} --seed {params.seed}"
        " --out {output} --job {params.job:q} > {log} 2>&1"


rule figure_ccd_sweeps:
    input:
        f"{RESULTS}/solvers/ccd/N{{n_joints}}_grid.csv",
    output:
        report(
            f"{FIGURES}/fig_6_1_ccd_sweeps_N{{n_joints}}.png",
            caption="../report/fig_6_1.rst",
            category="3 Inverse kinematics",
        ),
    log:
        f"{LOGS}/figure_ccd_sweeps/N{{n_joints}}.log",
    benchmark:
        f"{BENCH}/figure_ccd_sweeps/N{{n_joints}}.tsv"
    params:
        job=job("figure_ccd_sweeps"),
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure ccd-sweeps --grid {input} --out {output} --job {params.job:q} > {log} 2>&1"


rule figure_min_distance:
    input:
        lambda w: [evaluation_file(w.variant, w.n_joints, 0)],
    output:
        report(
            f"{FIGURES}/fig_6_3_min_distance_{{variant}}_N{{n_joints}}.png",
            caption="../report/fig_6_3.rst",
            category="6 Evaluation",
        ),
    log:
        f"{LOGS}/figure_min_distance/{{variant}}_N{{n_joints}}.log",
    benchmark:
        f"{BENCH}/figure_min_distance/{{variant}}_N{{n_joints}}.tsv"
    params:
        job=job("figure_min_distance"),
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure min-distance --evaluations {input} --out {output} --job {params.job:q} > {log} 2>&1"


rule figure_ccd_trajectory:
    output:
        report(
            f"{FIGURES}/fig_3_11_ccd_trajectory_N{{n_joints}}.png",
            caption="../report/fig_3_11.rst",
            category="3 Inverse kinematics",
        ),
    log:
        f"{LOGS}/figure_ccd_trajectory/N{{n_joints}}.log",
    benchmark:
        f"{BENCH}/figure_ccd_trajectory/N{{n_joints}}.tsv"
    params:
        job=job("figure_ccd_trajectory"),
        budget_factor=config["solvers"]["budget_factor"],
        segment_length=config["env"]["segment_length"],
        epsilon=config["env"]["epsilon"],
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure ccd-trajectory --n-joints {wildcards.n_joints} --budget-factor {params.budget_factor}"
        " --segment-length {params.segment_length} --epsilon {params.epsilon}"
        " --out {output} --job {params.job:q} > {log} 2>&1"


rule figure_ccd_runtime:
    input:
        f"{RESULTS}/solvers/ccd/runtime.csv",
    output:
        report(
            f"{FIGURES}/fig_4_6_ccd_runtime.png",
            caption="../report/fig_4_6.rst",
            category="4 Method",
        ),
    log:
        f"{LOGS}/figure_ccd_runtime.log",
    benchmark:
        f"{BENCH}/figure_ccd_runtime.tsv"
    params:
        job=job("figure_ccd_runtime"),
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure ccd-runtime --runtime {input} --out {output} --job {params.job:q} > {log} 2>&1"
