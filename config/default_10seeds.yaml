# Overlay on config/config.yaml: every latent and supervised cell of the thesis's Table 6.1 (docs/thesis.md §6: the VAE
# rows at N = 2, 5, 10, 15, the supervised rows at N = 2, 5, 10), and the baseline rows beside them, with 10 seeds at
# the default config's budget: 45,000 env steps a run (27,000 at N = 2), ~11,000 updates against the thesis's
# 100,000, gamma 0, the default's latent models. The question "is there, at every Table 6.1 cell, a documented setting
# whose 10-seed mean is at or above the thesis's value at no more than its budget?": config/thesis_her.yaml's
# baseline_her_gamma0 meets it for the baseline row at every N; this config measures the other rows.
#   snakemake reports/table_6_1.csv --cores 2 --configfile config/config.yaml config/default_10seeds.yaml
# Results go to results/default_10seeds (the name below), the MLflow experiment ikrl-default-10seeds.
name: default_10seeds
mlflow:
  experiment: ikrl-default-10seeds
solvers:
  n_joints: [2, 5, 10, 15]
ccd_runtime:
  n_joints: [2, 5, 10, 15]
sac:
  n_joints: [2, 5, 10, 15]
  n_joints_by_variant:   # as config/thesis.yaml (docs/thesis.md §6): SAC + supervised up to N = 10
    super_distance: [2, 5, 10]
    super_imitation: [2, 5, 10]
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
latent:
  experiments:
    - {kind: vae, loss: distance, n_joints: [2, 5, 10, 15], latent_dims: [2, 4, 8]}
    - {kind: vae, loss: imitation, n_joints: [2, 5, 10, 15], latent_dims: [4]}
    - {kind: supervised, loss: distance, n_joints: [2, 5, 10]}
    - {kind: supervised, loss: imitation, n_joints: [2, 5, 10]}
