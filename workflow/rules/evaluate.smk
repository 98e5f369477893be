# Evaluation on the polar grid of Table 6.1, by the environment's rules.


rule evaluate_solver:
    output:
        evaluation_file("{solver}", "{n_joints}", "{seed}"),
    log:
        f"{LOGS}/evaluate_solver/{{solver}}_N{{n_joints}}_seed{{seed}}.log",
    benchmark:
        f"{BENCH}/evaluate_solver/{{solver}}_N{{n_joints}}_seed{{seed}}.tsv"
    conda:
        "../envs/ikrl.yaml"
    params:
        job=job("evaluate_solver"),
        env=env_args(),
        grid_size=config["evaluation"]["grid_size"],
    shell:
        "ikrl evaluate-solver --solver {wildcards.solver} --n-joints {wildcards.n_joints}"
        " --seed {wildcards.seed} --grid-size {params.grid_size} {params.env}"
        " --out {output} --job {params.job:q} > {log} 2>&1"


# Every trained policy off Table 6.1's protocol, with no retraining (ikrl.evaluate.robustness_rows): the grid at
# epsilon / 2 and 2 epsilon, and targets drawn by eq. 4.4 from random start poses. One job for the config's
# policies; the results archive (rule publish) carries its table.
rule robustness:
    input:
        [policy_file(v, n, s) for v, n, s in sac_runs()],
    output:
        REPORTS.robustness,
    log:
        f"{LOGS}/robustness.log",
    benchmark:
        f"{BENCH}/robustness.tsv"
    conda:
        "../envs/ikrl.yaml"
    params:
        job=job("robustness"),
        env=env_args(),
        grid_size=config["evaluation"]["grid_size"],
    shell:
        "ikrl robustness --checkpoints {input} --grid-size {params.grid_size} {params.env}"
        " --out {output} --job {params.job:q} > {log} 2>&1"
