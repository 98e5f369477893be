# Overlay on config/thesis.yaml: better latent models, the same sound agent. Does a decoder that generalises change
# the thesis's answer at large N? latent_4_her_gamma0 and super_distance_her_gamma0 (goal relabelling and gamma 0,
# as baseline_her_gamma0 sets them) at N = 10, 15 and 20 on latent models trained at thesis size (Table 9.2) on the
# default config's relative inputs (target - end effector, cos and sin of the angles: models that generalise at
# N >= 10, docs/latent-models.md) instead of Table 4.1's raw ones, 5 model seeds each, Table 5.1 selecting over
# them; beside baseline_her_gamma0. 5 SAC seeds, Table 9.3 and Alg. 1's schedule, learning curves for every seed.
#   snakemake reports/table_6_1.csv publish --configfile config/thesis.yaml config/thesis_latent_relative.yaml
# Results go to results/thesis_latent_relative (the name below).
name: thesis_latent_relative
solvers:
  n_joints: [10, 15, 20]
ccd_runtime:
  n_joints: [10, 15, 20]
sac:
  variants: [baseline_her_gamma0, latent_4_her_gamma0, super_distance_her_gamma0]
  n_joints: [10, 15, 20]
  n_joints_by_variant: null
  seeds: [0, 1, 2, 3, 4]
  # every seed's policy on a 9 x 9 grid every 50,000 env steps while it trains (changes nothing of the training)
  learning_curve: {every: 50000, grid_size: 9}
latent:
  seeds: [0, 1, 2, 3, 4]
  experiments:
    - {kind: vae, loss: distance, n_joints: [10, 15, 20], latent_dims: [4]}
    - {kind: supervised, loss: distance, n_joints: [10, 15, 20]}
  hyperparameters:
    vae: {features: relative}
    supervised: {features: relative}
