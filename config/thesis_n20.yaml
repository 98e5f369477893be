# Overlay on config/thesis.yaml: candidates for N = 20 at the thesis protocol, 10 seeds. There
# config/thesis_her.yaml's baseline_her_gamma0 solves half the grid though the optimum of its myopic objective
# solves all of it: its critic undervalues the actions it should take, which its policy never tries (docs/findings.md,
# "Why N = 20 stays at half the grid"; analyses/myopic_gap.py). baseline_her_gamma0_entropy_auto explores more (target
# entropy -N = -20 instead of Table 9.3's -40); baseline_her_gamma05 bootstraps over a short horizon (gamma 0.5, as
# good as gamma 0 at N = 5 and 10 at the default budget).
#   snakemake reports/table_6_1.csv --configfile config/thesis.yaml config/thesis_n20.yaml
# Results go to results/thesis_n20 (the name below).
name: thesis_n20
solvers:
  n_joints: [20]
ccd_runtime:
  n_joints: [20]
sac:
  variants: [baseline_her_gamma0_entropy_auto, baseline_her_gamma05]
  n_joints: [20]
  n_joints_by_variant: null
latent:
  experiments: []
