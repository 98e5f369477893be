# Overlay on config/thesis.yaml: both critic-side candidates for N = 20 together, at the thesis protocol, 10 seeds:
# config/thesis_her.yaml's baseline_her_gamma0 (relabelling, gamma 0) with critics of [256, 256]
# (config/thesis_n20_critic256.yaml) and batches of 256 (config/thesis_n20_batch256.yaml) in place of Table 9.3's
# [128, 128] and 32; each helped alone at N = 20 (docs/results/n20-model-free.md).
#   snakemake reports/table_6_1.csv --configfile config/thesis.yaml config/thesis_n20_critic256_batch256.yaml
# Results go to results/thesis_n20_critic256_batch256 (the name below).
name: thesis_n20_critic256_batch256
solvers:
  n_joints: [20]
ccd_runtime:
  n_joints: [20]
sac:
  variants: [baseline_her_gamma0]
  n_joints: [20]
  n_joints_by_variant: null
  hyperparameters:
    critic_hidden: [256, 256]
    batch_size: 256
latent:
  experiments: []
