# Overlay on config/thesis.yaml: the learned next-end-effector critic on the next angles
# (baseline_her_gamma0_learned_angles, docs/results/n20-model-free.md) at N = 2-15, beside the same agent without
# the feature (baseline_her_gamma0): is it at least as good where relabelling with a myopic critic already works?
# Thesis protocol (Table 9.3, Alg. 1's schedule, 5,000 episodes), 10 seeds, learning curves for every seed.
#   snakemake reports/table_6_1.csv publish --configfile config/thesis.yaml config/thesis_model_free.yaml
# Results go to results/thesis_model_free (the name below); N = 20 is config/thesis_n20_learned.yaml's.
name: thesis_model_free
solvers:
  n_joints: [2, 5, 10, 15]
ccd_runtime:
  n_joints: [2, 5, 10, 15]
sac:
  variants: [baseline_her_gamma0, baseline_her_gamma0_learned_angles]
  n_joints: [2, 5, 10, 15]
  n_joints_by_variant: null
  # every seed's policy on a 9 x 9 grid every 50,000 env steps while it trains (changes nothing of the training)
  learning_curve: {every: 50000, grid_size: 9}
latent:
  experiments: []
