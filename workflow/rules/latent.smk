# Datasets and latent models (thesis Ch. 4-5): a dataset per (N, target mode), a model per
# (kind, N, latent dim, loss, seed) -- every seed of a group in one job -- and the best checkpoint
# per (kind, N, latent dim, loss) across seeds (Table 5.1), which the latent SAC actors load.
# latent_dim 0 = supervised.


rule make_dataset:
    output:
        f"{RESULTS}/datasets/target_gaussian_{{target_mode}}/N{{n_joints}}_seed{{seed}}.npz",
    log:
        f"{LOGS}/make_dataset/{{target_mode}}_N{{n_joints}}_seed{{seed}}.log",
    benchmark:
        f"{BENCH}/make_dataset/{{target_mode}}_N{{n_joints}}_seed{{seed}}.tsv"
    wildcard_constraints:
        target_mode="position|action",
    conda:
        "../envs/ikrl.yaml"
    params:
        job=job("make_dataset"),
        sizes=lambda w: " ".join(f"--{split} {size}" for split, size in config["datasets"]["sizes"].items()),
        std=config["datasets"]["std"],
        truncation=config["datasets"]["truncation"],
        segment_length=config["env"]["segment_length"],
    shell:
        "ikrl make-dataset --n-joints {wildcards.n_joints} --mode target_gaussian"
        " --target-mode {wildcards.target_mode} --seed {wildcards.seed} {params.sizes}"
        " --std {params.std} --truncation {params.truncation} --segment-length {params.segment_length}"
        " --out {output} --job {params.job:q} > {log} 2>&1"


# One job per (kind, loss, N, latent dim) trains every seed of latent.seeds as one population
# (ikrl.latent.population: the seeds' models batched in one process, or seed after seed with
# latent.batching: sequential; each as if trained alone).
LATENT_GROUP = ("{kind}", "{loss}", "{n_joints}", "{latent_dim}")


rule train_latent:
    input:
        lambda w: dataset_file(w.loss, w.n_joints),
    output:
        best=[latent_run_file(*LATENT_GROUP, s, "best.pt") for s in config["latent"]["seeds"]],
        last=[latent_run_file(*LATENT_GROUP, s, "last.pt") for s in config["latent"]["seeds"]],
        history=[latent_run_file(*LATENT_GROUP, s, "history.csv") for s in config["latent"]["seeds"]],
    log:
        f"{LOGS}/train_latent/{{kind}}_{{loss}}_N{{n_joints}}_z{{latent_dim}}.log",
    benchmark:
        FILES.training_benchmark(
            "train_latent", kind="{kind}", loss="{loss}", n_joints="{n_joints}", latent_dim="{latent_dim}"
        )
    wildcard_constraints:
        kind=LATENT_KIND_PATTERN,
        loss="distance|imitation",
        latent_dim=r"\d+",
    conda:
        "../envs/ikrl.yaml"
    threads: 1
    resources:
        # a thesis-size seed is ~6 min here (5,001 epochs, bfloat16), stacked or one after another: x 4 (docs/cluster.md)
        runtime=30 + 25 * len(config["latent"]["seeds"]),
        mem_mb=1500 + 200 * len(config["latent"]["seeds"]),
    params:
        job=job("train_latent", seeds=grid.seeds_tag(config["latent"]["seeds"])),
        seeds=" ".join(map(str, config["latent"]["seeds"])),
        hyperparameters=lambda w: json.dumps(config["latent"]["hyperparameters"][w.kind], sort_keys=True),
        checkpoint_interval=config["latent"]["checkpoint_interval"],
        batching=config["latent"]["batching"],
        out=lambda w: latent_run_file(w.kind, w.loss, w.n_joints, w.latent_dim, "{seed}", "best.pt"),
        history=lambda w: latent_run_file(w.kind, w.loss, w.n_joints, w.latent_dim, "{seed}", "history.csv"),
    shell:
        "ikrl train-latent --kind {wildcards.kind} --n-joints {wildcards.n_joints}"
        " --latent-dim {wildcards.latent_dim} --loss {wildcards.loss} --seeds {params.seeds}"
        " --dataset {input} --hyperparameters {params.hyperparameters:q} --history {params.history:q}"
        " --checkpoint-interval {params.checkpoint_interval} --batching {params.batching}"
        " --out {params.out:q} --job {params.job:q} > {log} 2>&1"
