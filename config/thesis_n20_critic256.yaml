# Overlay on config/thesis.yaml: a candidate for N = 20 at the thesis protocol, 10 seeds:
# config/thesis_her.yaml's baseline_her_gamma0 (relabelling, gamma 0; half the grid solved at N = 20) with critics of
# [256, 256] instead of Table 9.3's [128, 128]. Its learned critic is what limits it there (docs/findings.md,
# "Why N = 20 stays at half the grid": the same actor against the true reward solves the grid in the same updates), and at the default budget
# the wider critic solved more at N = 10 (0.81 against 0.77 of 289 targets drawn by eq. 4.4, 3 seeds).
#   snakemake reports/table_6_1.csv --configfile config/thesis.yaml config/thesis_n20_critic256.yaml
# Results go to results/thesis_n20_critic256 (the name below).
name: thesis_n20_critic256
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
latent:
  experiments: []
