# Datasets and latent models (thesis Ch. 4-5): a dataset per (N, target mode), a model per
# (kind, N, latent dim, loss, seed), and the best checkpoint per (kind, N, latent dim, loss)
# across seeds (Table 5.1), which the latent SAC actors load. latent_dim 0 = supervised.


rule make_dataset:
    output:
        f"{RESULTS}/datasets/target_gaussian_{{target_mode}}/N{{n_joints}}_seed{{seed}}.npz",
    log:
        f"{LOGS}/make_dataset/{{target_mode}}_N{{n_joints}}_seed{{seed}}.log",
    benchmark:
        f"{BENCH}/make_dataset/{{target_mode}}_N{{n_joints}}_seed{{seed}}.tsv"
    wildcard_constraints:
        target_mode="position|action",
    params:
        job=job("make_dataset"),
        sizes=lambda w: " ".join(f"--{split} {size}" for split, size in config["datasets"]["sizes"].items()),
        std=config["datasets"]["std"],
        truncation=config["datasets"]["truncation"],
        segment_length=config["env"]["segment_length"],
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl make-dataset --n-joints {wildcards.n_joints} --mode target_gaussian"
        " --target-mode {wildcards.target_mode} --seed {wildcards.seed} {params.sizes}"
        " --std {params.std} --truncation {params.truncation} --segment-length {params.segment_length}"
        " --out {output} --job {params.job:q} > {log} 2>&1"


rule train_latent:
    input:
        lambda w: dataset_file(w.loss, w.n_joints),
    output:
        best=f"{RESULTS}/latent/{{kind}}_{{loss}}/N{{n_joints}}_z{{latent_dim}}_seed{{seed}}/best.pt",
        last=f"{RESULTS}/latent/{{kind}}_{{loss}}/N{{n_joints}}_z{{latent_dim}}_seed{{seed}}/last.pt",
        history=f"{RESULTS}/latent/{{kind}}_{{loss}}/N{{n_joints}}_z{{latent_dim}}_seed{{seed}}/history.csv",
    log:
        f"{LOGS}/train_latent/{{kind}}_{{loss}}_N{{n_joints}}_z{{latent_dim}}_seed{{seed}}.log",
    benchmark:
        f"{BENCH}/train_latent/{{kind}}_{{loss}}_N{{n_joints}}_z{{latent_dim}}_seed{{seed}}.tsv"
    wildcard_constraints:
        kind="vae|supervised",
        loss="distance|imitation",
        latent_dim=r"\d+",
    params:
        job=job("train_latent"),
        hyperparameters=lambda w: json.dumps(config["latent"]["hyperparameters"][w.kind], sort_keys=True),
        checkpoint_interval=config["latent"]["checkpoint_interval"],
    threads: 1
    conda:
        "../envs/ikrl.yaml"
    shell:
        "ikrl train-latent --kind {wildcards.kind} --n-joints {wildcards.n_joints}"
        " --latent-dim {wildcards.latent_dim} --loss {wildcards.loss} --seed {wildcards.seed}"
        " --dataset {input} --hyperparameters {params.hyperparameters:q} --history {output.history}"
        " --checkpoint-interval {params.checkpoint_interval}"
        " --out {output.best} --job {params.job:q} > {log} 2>&1"
