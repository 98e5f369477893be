# Overlay on config/thesis.yaml: goal relabelling (HER) at the thesis protocol, every N, 10 seeds:
# baseline_her_gamma0 (relabelling and a myopic critic, the best setting at the default budget) and
# baseline_her (relabelling alone, Table 9.3's gamma 0.98), and the baseline, with learning curves.
#   snakemake reports/table_6_1.csv --configfile config/thesis.yaml config/thesis_her.yaml
# Results go to results/thesis_her (the name below).
name: thesis_her
solvers:
  n_joints: [2, 5, 10, 15, 20]
sac:
  # the baseline again beside them, so that the learning-curve figure (reports/<config>/figures/fig_sac_relabelling_solved_ratio.png)
  # compares them in one config; its numbers are config/thesis.yaml's baseline row (same seeds, same training)
  variants: [baseline, baseline_her_gamma0, baseline_her]
  n_joints: [2, 5, 10, 15, 20]
  n_joints_by_variant: null
  # every seed's policy on a 9 x 9 grid every 50,000 env steps while it trains (changes nothing of the training;
  # ~40 evaluations of ~0.15 s a seed at N = 20, whose runs are ~2M env steps)
  learning_curve: {every: 50000, grid_size: 9}
latent:
  experiments: []
