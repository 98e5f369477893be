# Soft Actor-Critic: one training job per (variant, N, seed), then its evaluation on the
# polar grid of Table 6.1 (the same protocol as the classical solvers). The latent variants
# freeze the latent model that Table 5.1 selected for them (ikrl.variants).


rule train_sac:
    input:
        latent_table=lambda w: latent_table_input(w.variant),
    output:
        checkpoint=f"{RESULTS}/sac/{{variant}}/N{{n_joints}}_seed{{seed}}/policy.pt",
        history=f"{RESULTS}/sac/{{variant}}/N{{n_joints}}_seed{{seed}}/history.csv",
    log:
        f"{LOGS}/train_sac/{{variant}}_N{{n_joints}}_seed{{seed}}.log",
    benchmark:
        f"{BENCH}/train_sac/{{variant}}_N{{n_joints}}_seed{{seed}}.tsv"
    wildcard_constraints:
        variant="|".join(SAC_VARIANTS),
    params:
        job=job("train_sac"),
        hyperparameters=lambda w: sac_hyperparameters(w.n_joints),
        env=env_args(n_time_steps=config["sac"]["train_n_time_steps"]),
        checkpoint_interval=config["sac"]["checkpoint_interval"],
        latent=latent_table_flag,
    threads: 1
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl train-sac --variant {wildcards.variant} --n-joints {wildcards.n_joints} --seed {wildcards.seed}"
        " --hyperparameters {params.hyperparameters:q} {params.env} {params.latent}"
        " --history {output.history} --checkpoint-interval {params.checkpoint_interval}"
        " --out {output.checkpoint} --job {params.job:q} > {log} 2>&1"


rule evaluate_policy:
    input:
        f"{RESULTS}/sac/{{variant}}/N{{n_joints}}_seed{{seed}}/policy.pt",
    output:
        evaluation=f"{RESULTS}/evaluation/{{variant}}/N{{n_joints}}_seed{{seed}}.csv",
        angles=f"{RESULTS}/visited_angles/{{variant}}/N{{n_joints}}_seed{{seed}}.npy",
        trajectory=f"{RESULTS}/trajectories/{{variant}}/N{{n_joints}}_seed{{seed}}.csv",
    log:
        f"{LOGS}/evaluate_policy/{{variant}}_N{{n_joints}}_seed{{seed}}.log",
    benchmark:
        f"{BENCH}/evaluate_policy/{{variant}}_N{{n_joints}}_seed{{seed}}.tsv"
    wildcard_constraints:
        variant="|".join(SAC_VARIANTS),
    params:
        job=job("evaluate_policy"),
        env=env_args(),
        grid_size=config["evaluation"]["grid_size"],
    threads: 1
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl evaluate-policy --checkpoint {input} --variant {wildcards.variant} --n-joints {wildcards.n_joints}"
        " --seed {wildcards.seed} --grid-size {params.grid_size} {params.env}"
        " --visited-angles {output.angles} --trajectory {output.trajectory}"
        " --out {output.evaluation} --job {params.job:q} > {log} 2>&1"
