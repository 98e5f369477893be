# Overlay on config/thesis.yaml: what moves the solved ratio at the thesis protocol.
# The thesis code's two SAC defects as options (docs/thesis.md §8.1 done mask, §8.2 acting with the mean),
# the discount, the target entropy, and goal relabelling (HER), baseline actor, N = 5 and 10,
# seeds 0-4 (ikrl.variants names each variant's settings):
#   snakemake reports/table_6_1.csv --configfile config/thesis.yaml config/thesis_ablations.yaml
# The reference row, the baseline itself (gamma 0.98, target entropy -40), is the same run as
# config/thesis.yaml's baseline at those seeds: a seed's numbers do not depend on the population.
name: thesis_ablations
solvers:
  n_joints: [5, 10]
sac:
  variants: [baseline, baseline_thesis_done, baseline_mean_acting, baseline_gamma0, baseline_gamma05,
             baseline_gamma09, baseline_entropy_auto, baseline_her, baseline_her_gamma0]
  n_joints: [5, 10]
  n_joints_by_variant: null
  seeds: [0, 1, 2, 3, 4]
latent:
  experiments: []
