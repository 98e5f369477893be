# Classical IK solvers, unconstrained: the CCD sweeps heatmap (Fig. 3.12 / 6.1) and
# the CCD runtime study (Fig. 4.6).


rule solve_grid:
    output:
        FILES.solver_grid("{solver}", "{n_joints}"),
    log:
        f"{LOGS}/solve_grid/{{solver}}_N{{n_joints}}.log",
    benchmark:
        f"{BENCH}/solve_grid/{{solver}}_N{{n_joints}}.tsv"
    conda:
        "../envs/ikrl.yaml"
    params:
        job=job("solve_grid"),
        grid_size=config["evaluation"]["grid_size"],
        budget_factor=config["solvers"]["budget_factor"],
        segment_length=config["env"]["segment_length"],
        epsilon=config["env"]["epsilon"],
    shell:
        "ikrl solve-grid --solver {wildcards.solver} --n-joints {wildcards.n_joints}"
        " --grid-size {params.grid_size} --budget-factor {params.budget_factor}"
        " --segment-length {params.segment_length} --epsilon {params.epsilon}"
        " --out {output} --job {params.job:q} > {log} 2>&1"


rule ccd_runtime:
    output:
        FILES.ccd_runtime(),
    log:
        f"{LOGS}/ccd_runtime.log",
    benchmark:
        f"{BENCH}/ccd_runtime.tsv"
    conda:
        "../envs/ikrl.yaml"
    params:
        job=job("ccd_runtime"),
        n_joints=" ".join(str(n) for n in config["ccd_runtime"]["n_joints"]),
        n_targets=config["ccd_runtime"]["n_targets"],
        seed=config["ccd_runtime"]["seed"],
        budget_factor=config["solvers"]["budget_factor"],
        epsilon=config["env"]["epsilon"],
    shell:
        "ikrl ccd-runtime --n-joints {params.n_joints} --n-targets {params.n_targets}"
        " --seed {params.seed} --budget-factor {params.budget_factor} --epsilon {params.epsilon}"
        " --out {output} --job {params.job:q} > {log} 2>&1"
