# Soft Actor-Critic: one training job per (variant, N) trains all the config's seeds as one population
# (ikrl.sac.population: the seeds batched in one process, each as if it ran alone), then one job
# evaluates each seed's policy on the polar grid of Table 6.1 (the protocol of the classical solvers).
# `sac.seeds_per_job` splits the seeds into several populations: a pair of rules per group of seeds
# (train_sac, evaluate_policy; then train_sac_2, evaluate_policy_2, ...), since a rule's outputs
# (one policy.pt per seed) are fixed per rule. Every seed keeps its own files and MLflow run.
# The latent variants freeze the latent model that Table 5.1 selected for them (ikrl.variants).


for index, seeds in enumerate(sac_seed_groups()):
    tag = grid.seeds_tag(seeds)
    suffix = "" if index == 0 else f"_{index + 1}"

    rule:
        name:
            f"train_sac{suffix}"
        input:
            latent_table=latent_table_input,
        output:
            checkpoints=[policy_file(*CELL, s) for s in seeds],
            histories=[history_file(*CELL, s) for s in seeds],
        log:
            f"{LOGS}/train_sac/{{variant}}_N{{n_joints}}_seeds{tag}.log",
        benchmark:
            FILES.training_benchmark("train_sac", variant="{variant}", n_joints="{n_joints}", seeds=tag)
        wildcard_constraints:
            variant="|".join(SAC_VARIANTS),
        group:
            "sac_run"  # on a cluster: the population and its evaluation in one allocation (ignored locally)
        conda:
            "../envs/ikrl.yaml"
        threads: 1
        resources:
            runtime=sac_runtime_minutes(len(seeds)),
            mem_mb=1000 + 300 * len(seeds),
        params:
            job=job("train_sac", seeds=tag),
            seeds=" ".join(map(str, seeds)),
            hyperparameters=lambda w: sac_hyperparameters(w.n_joints),
            env=env_args(n_time_steps=config["sac"]["train_n_time_steps"]),
            checkpoint_interval=config["sac"]["checkpoint_interval"],
            learning_curve=learning_curve_flag(),
            latent=latent_table_flag,
            out=per_seed(policy_file),
            history=per_seed(history_file),
        shell:
            "ikrl train-sac --variant {wildcards.variant} --n-joints {wildcards.n_joints} --seeds {params.seeds}"
            " --hyperparameters {params.hyperparameters:q} {params.env} {params.latent}"
            " --history {params.history:q} --checkpoint-interval {params.checkpoint_interval} {params.learning_curve}"
            " --out {params.out:q} --job {params.job:q} > {log} 2>&1"

    rule:
        name:
            f"evaluate_policy{suffix}"
        input:
            [policy_file(*CELL, s) for s in seeds],
        output:
            evaluations=[evaluation_file(*CELL, s) for s in seeds],
            angles=[angles_file(*CELL, s) for s in seeds],
            trajectories=[trajectory_file(*CELL, s) for s in seeds],
        log:
            f"{LOGS}/evaluate_policy/{{variant}}_N{{n_joints}}_seeds{tag}.log",
        benchmark:
            f"{BENCH}/evaluate_policy/{{variant}}_N{{n_joints}}_seeds{tag}.tsv"
        wildcard_constraints:
            variant="|".join(SAC_VARIANTS),
        # before the next population starts: a long run's results land as each population finishes
        priority: 1
        group:
            "sac_run"
        conda:
            "../envs/ikrl.yaml"
        threads: 1
        resources:
            runtime=5 + 2 * len(seeds),
            mem_mb=1500,
        params:
            job=job("evaluate_policy", seeds=tag),
            seeds=" ".join(map(str, seeds)),
            env=env_args(),
            grid_size=config["evaluation"]["grid_size"],
            checkpoint=per_seed(policy_file),
            out=per_seed(evaluation_file),
            angles=per_seed(angles_file),
            trajectory=per_seed(trajectory_file),
        shell:
            "ikrl evaluate-policy --checkpoint {params.checkpoint:q} --variant {wildcards.variant}"
            " --n-joints {wildcards.n_joints} --seeds {params.seeds} --grid-size {params.grid_size} {params.env}"
            " --visited-angles {params.angles:q} --trajectory {params.trajectory:q}"
            " --out {params.out:q} --job {params.job:q} > {log} 2>&1"
