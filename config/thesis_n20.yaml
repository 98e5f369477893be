# Overlay on config/thesis.yaml: a candidate for N = 20 at the thesis protocol, 10 seeds (issue 14). There
# config/thesis_her.yaml's baseline_her_gamma0 solves half the grid, under-trained (README, "Reproducing the
# thesis": the optimum of its myopic objective solves every target). baseline_her_gamma05 relabels as it does
# with gamma 0.5, a horizon that is short but not myopic (as good as gamma 0 at N = 5 and 10 at the default budget).
#   snakemake reports/table_6_1.csv --configfile config/thesis.yaml config/thesis_n20.yaml
# Results go to results/thesis_n20 (the name below).
name: thesis_n20
solvers:
  n_joints: [20]
ccd_runtime:
  n_joints: [20]
sac:
  variants: [baseline_her_gamma05]
  n_joints: [20]
  n_joints_by_variant: null
latent:
  experiments: []
