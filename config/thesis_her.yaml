# Overlay on config/thesis.yaml: goal relabelling (HER) at the thesis protocol, every N, 10 seeds (issue 14):
# baseline_her_gamma0 (relabelling and a myopic critic, the best setting at the default budget) and
# baseline_her (relabelling alone, Table 9.3's gamma 0.98), beside config/thesis.yaml's baseline row.
#   snakemake reports/table_6_1.csv --configfile config/thesis.yaml config/thesis_her.yaml
# Results go to results/thesis_her (the name below).
name: thesis_her
solvers:
  n_joints: [2, 5, 10, 15, 20]
sac:
  variants: [baseline_her_gamma0, baseline_her]
  n_joints: [2, 5, 10, 15, 20]
  n_joints_by_variant: null
latent:
  experiments: []
