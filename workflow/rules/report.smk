# What people look at: reports/table_6_1.csv and reports/figures/*.png.
# Asking for the table builds every figure too, so the one main command yields the report.


rule table_6_1:
    input:
        evaluations=table_evaluations(),
        figures=report_figures(),
        tables=report_tables(),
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
        lambda w: [evaluation_file(w.variant, w.n_joints, s) for s in seeds_of(w.variant)],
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


rule table_5_2:
    input:
        histories=[history_file(v, n, s) for v, n, s in sac_runs()],
    output:
        report("reports/table_5_2.csv", caption="../report/table_5_2.rst", category="5 Experiments"),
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


rule figure_training:
    input:
        lambda w: [history_file(w.variant, n, s) for n in config["sac"]["n_joints"] for s in config["sac"]["seeds"]],
    output:
        report(
            f"{FIGURES}/fig_5_6_training_{{variant}}.png",
            caption="../report/fig_5_6.rst",
            category="5 Experiments",
        ),
    log:
        f"{LOGS}/figure_training/{{variant}}.log",
    benchmark:
        f"{BENCH}/figure_training/{{variant}}.tsv"
    params:
        job=job("figure_training"),
        groups=lambda w: training_groups(w.variant),
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure training-curves {params.groups} --title 'SAC {wildcards.variant}'"
        " --out {output} --job {params.job:q} > {log} 2>&1"


rule figure_alpha_loss:
    input:
        lambda w: [history_file(w.variant, w.n_joints, s) for s in config["sac"]["seeds"]],
    output:
        report(
            f"{FIGURES}/fig_9_1_alpha_loss_{{variant}}_N{{n_joints}}.png",
            caption="../report/fig_9_1.rst",
            category="9 Appendix",
        ),
    log:
        f"{LOGS}/figure_alpha_loss/{{variant}}_N{{n_joints}}.log",
    benchmark:
        f"{BENCH}/figure_alpha_loss/{{variant}}_N{{n_joints}}.tsv"
    params:
        job=job("figure_alpha_loss"),
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure alpha-loss --histories {input} --title 'SAC {wildcards.variant}, N = {wildcards.n_joints}'"
        " --out {output} --job {params.job:q} > {log} 2>&1"


rule figure_inference:
    input:
        lambda w: trajectory_file(w.variant, w.n_joints, config["sac"]["seeds"][0]),
    output:
        report(
            f"{FIGURES}/fig_5_7_inference_{{variant}}_N{{n_joints}}.png",
            caption="../report/fig_5_7.rst",
            category="5 Experiments",
        ),
    log:
        f"{LOGS}/figure_inference/{{variant}}_N{{n_joints}}.log",
    benchmark:
        f"{BENCH}/figure_inference/{{variant}}_N{{n_joints}}.tsv"
    params:
        job=job("figure_inference"),
        segment_length=config["env"]["segment_length"],
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure inference --trajectory {input} --segment-length {params.segment_length}"
        " --title 'SAC {wildcards.variant}, N = {wildcards.n_joints}' --out {output} --job {params.job:q} > {log} 2>&1"


rule figure_distance_per_step:
    input:
        lambda w: trajectory_file(w.variant, w.n_joints, config["sac"]["seeds"][0]),
    output:
        report(
            f"{FIGURES}/fig_5_8_distance_{{variant}}_N{{n_joints}}.png",
            caption="../report/fig_5_8.rst",
            category="5 Experiments",
        ),
    log:
        f"{LOGS}/figure_distance_per_step/{{variant}}_N{{n_joints}}.log",
    benchmark:
        f"{BENCH}/figure_distance_per_step/{{variant}}_N{{n_joints}}.tsv"
    params:
        job=job("figure_distance_per_step"),
        epsilon=config["env"]["epsilon"],
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure distance-per-step --trajectory {input} --epsilon {params.epsilon}"
        " --title 'SAC {wildcards.variant}, N = {wildcards.n_joints}' --out {output} --job {params.job:q} > {log} 2>&1"


rule figure_steps_needed:
    input:
        lambda w: [evaluation_file(w.variant, w.n_joints, s) for s in seeds_of(w.variant)],
    output:
        report(
            f"{FIGURES}/fig_6_4_steps_{{variant}}_N{{n_joints}}.png",
            caption="../report/fig_6_4.rst",
            category="6 Evaluation",
        ),
    log:
        f"{LOGS}/figure_steps_needed/{{variant}}_N{{n_joints}}.log",
    benchmark:
        f"{BENCH}/figure_steps_needed/{{variant}}_N{{n_joints}}.tsv"
    params:
        job=job("figure_steps_needed"),
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure steps-needed --evaluations {input} --out {output} --job {params.job:q} > {log} 2>&1"


rule figure_angles:
    input:
        lambda w: [angles_file(v, w.n_joints, s) for v in config["sac"]["variants"] for s in config["sac"]["seeds"]],
    output:
        report(
            f"{FIGURES}/fig_6_2_angles_N{{n_joints}}.png",
            caption="../report/fig_6_2.rst",
            category="6 Evaluation",
        ),
    log:
        f"{LOGS}/figure_angles/N{{n_joints}}.log",
    benchmark:
        f"{BENCH}/figure_angles/N{{n_joints}}.tsv"
    params:
        job=job("figure_angles"),
        groups=lambda w: angle_groups(w.n_joints),
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure angle-histograms {params.groups} --title 'Joint angles (q0, q1) of visited states, N = {wildcards.n_joints}'"
        " --out {output} --job {params.job:q} > {log} 2>&1"


rule table_5_1:
    input:
        latent_selections(),
    output:
        report("reports/table_5_1.csv", caption="../report/table_5_1.rst", category="5 Experiments"),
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
        "ikrl table-5-1 --selections {input} --config-name {params.config_name}"
        " --out {output} --job {params.job:q} > {log} 2>&1"


rule figure_uniform_end_effectors:
    output:
        report(
            f"{FIGURES}/fig_4_4_uniform_end_effectors.png",
            caption="../report/fig_4_4.rst",
            category="4 Method",
        ),
    log:
        f"{LOGS}/figure_uniform_end_effectors.log",
    benchmark:
        f"{BENCH}/figure_uniform_end_effectors.tsv"
    params:
        job=job("figure_uniform_end_effectors"),
        seed=config["datasets"]["seed"],
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure uniform-ee --n-joints-list 2 5 10 15 20 --seed {params.seed}"
        " --out {output} --job {params.job:q} > {log} 2>&1"


rule figure_ccd_angle_pairs:
    output:
        report(
            f"{FIGURES}/fig_4_5_ccd_angle_pairs.png",
            caption="../report/fig_4_5.rst",
            category="4 Method",
        ),
    log:
        f"{LOGS}/figure_ccd_angle_pairs.log",
    benchmark:
        f"{BENCH}/figure_ccd_angle_pairs.tsv"
    params:
        job=job("figure_ccd_angle_pairs"),
        seed=config["datasets"]["seed"],
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure ccd-angle-pairs --n-joints 2 --seed {params.seed}"
        " --title 'Joint angles of CCD solutions, N = 2' --out {output} --job {params.job:q} > {log} 2>&1"


rule figure_validation_curves:
    input:
        lambda w: validation_histories(w.kind, w.loss),
    output:
        report(
            f"{FIGURES}/fig_5_latent_{{kind}}_{{loss}}.png",
            caption="../report/fig_5_latent.rst",
            category="5 Experiments",
        ),
    log:
        f"{LOGS}/figure_validation_curves/{{kind}}_{{loss}}.log",
    benchmark:
        f"{BENCH}/figure_validation_curves/{{kind}}_{{loss}}.tsv"
    wildcard_constraints:
        kind="vae|supervised",
        loss="distance|imitation",
    params:
        job=job("figure_validation_curves"),
        panels=lambda w: validation_panels(w.kind, w.loss),
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl figure validation-curves {params.panels} --column val_distance"
        " --title '{wildcards.kind} models, {wildcards.loss} loss: validation distance (mean ± std over seeds)'"
        " --out {output} --job {params.job:q} > {log} 2>&1"
