# On-demand analyses of a config's runs (analyses/*.py, whose numbers docs/findings.md quotes): no input of
# reports/table_6_1.csv leads here, so the main target never runs them. Ask for one file, or for rule `analyses`:
# every analysis the config's runs support (ikrl.grid.analysis_cells: arm_extension for every (variant, N),
# myopic_gap for the gamma-0 ones, and at each of their N the task's myopic_optimum and perfect_critic), training
# what is not trained yet:
#
#   snakemake --cores 2 reports/thesis_her/analyses/arm_extension/baseline_her_gamma0_N20.csv \
#       --configfile config/thesis.yaml config/thesis_her.yaml
#   snakemake --cores 2 analyses --configfile config/config.yaml
#
# Each job runs one script with explicit flags (the config's grid size and env rules; the seeds of sac.seeds) and
# writes a CSV with a row per seed into reports/<config>/analyses/<analysis>/. They read finished runs, or (the
# task's) none, and train no SAC run, so a job is no MLflow run: its CSV and its log are its record. The logic is
# the scripts'.


localrules:
    analyses,


rule analyses:
    input:
        [REPORTS.analysis(*cell) for cell in grid.analysis_cells(config)],


rule arm_extension:
    input:
        analysis_inputs,
    output:
        REPORTS.analysis("arm_extension", "{variant}", "{n_joints}"),
    log:
        f"{LOGS}/analyses/arm_extension/{{variant}}_N{{n_joints}}.log",
    benchmark:
        f"{BENCH}/arm_extension/{{variant}}_N{{n_joints}}.tsv"
    wildcard_constraints:
        variant="|".join(SAC_VARIANTS),
    conda:
        "../envs/ikrl.yaml"
    threads: 1
    params:
        run_dir=lambda w: FILES.sac_variant(w.variant),
        flags=f"{SEED_FLAGS} {TASK_FLAGS}",
    shell:
        "python analyses/arm_extension.py {params.run_dir} --n-joints {wildcards.n_joints} {params.flags}"
        " --out {output} > {log} 2>&1"


rule myopic_gap:
    input:
        analysis_inputs,
    output:
        REPORTS.analysis("myopic_gap", "{variant}", "{n_joints}"),
    log:
        f"{LOGS}/analyses/myopic_gap/{{variant}}_N{{n_joints}}.log",
    benchmark:
        f"{BENCH}/myopic_gap/{{variant}}_N{{n_joints}}.tsv"
    wildcard_constraints:
        variant="|".join(SAC_VARIANTS),
    conda:
        "../envs/ikrl.yaml"
    threads: 1
    params:
        run_dir=lambda w: FILES.sac_variant(w.variant),
        flags=f"{SEED_FLAGS} {GRID_FLAGS}",
    shell:
        "python analyses/myopic_gap.py {params.run_dir} --n-joints {wildcards.n_joints} {params.flags}"
        " --out {output} > {log} 2>&1"


# The task a config's gamma-0 agents learn, at each of their N (a file per N, no policy read): the one-step optimum's
# roll-out on the grid, and the config's actor trained against the true reward with its budget (Alg. 1's schedule).


rule myopic_optimum:
    output:
        REPORTS.analysis("myopic_optimum", None, "{n_joints}"),
    log:
        f"{LOGS}/analyses/myopic_optimum/N{{n_joints}}.log",
    benchmark:
        f"{BENCH}/myopic_optimum/N{{n_joints}}.tsv"
    conda:
        "../envs/ikrl.yaml"
    threads: 1
    params:
        flags=TASK_FLAGS,
    shell:
        "python analyses/myopic_optimum.py --n-joints {wildcards.n_joints} {params.flags} --out {output} > {log} 2>&1"


rule perfect_critic:
    output:
        REPORTS.analysis("perfect_critic", None, "{n_joints}"),
    log:
        f"{LOGS}/analyses/perfect_critic/N{{n_joints}}.log",
    benchmark:
        f"{BENCH}/perfect_critic/N{{n_joints}}.tsv"
    conda:
        "../envs/ikrl.yaml"
    threads: 1
    params:
        flags=lambda w: f"{perfect_critic_flags(w.n_joints)} {TASK_FLAGS}",
    shell:
        "python analyses/perfect_critic.py --n-joints {wildcards.n_joints} {params.flags} --out {output} > {log} 2>&1"
