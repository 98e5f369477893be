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
