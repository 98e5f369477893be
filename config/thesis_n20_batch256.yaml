# Overlay on config/thesis.yaml: a candidate for N = 20 at the thesis protocol, 10 seeds:
# config/thesis_her.yaml's baseline_her_gamma0 (relabelling, gamma 0; half the grid solved at N = 20, still
# learning when the budget ends) with batches of 256 instead of Table 9.3's 32 — the thesis's 5,000 episodes of
# 20 updates, each update on 8x the data (~2.8x the compute per episode at N = 20).
#   snakemake reports/table_6_1.csv --configfile config/thesis.yaml config/thesis_n20_batch256.yaml
# Results go to results/thesis_n20_batch256 (the name below).
name: thesis_n20_batch256
solvers:
  n_joints: [20]
ccd_runtime:
  n_joints: [20]
sac:
  variants: [baseline_her_gamma0]
  n_joints: [20]
  n_joints_by_variant: null
  hyperparameters:
    batch_size: 256
latent:
  experiments: []
