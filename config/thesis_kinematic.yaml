# Overlay on config/thesis.yaml: critics that also see the end effector their action leads to, at the thesis
# protocol, every N, 10 seeds. baseline_her_gamma0_kinematic is config/thesis_her.yaml's
# baseline_her_gamma0 (relabelling, gamma 0) with SACConfig.critic_features "kinematic": the critics' input
# concat(s, a) gains ee' = FK(q + a) and ee' - target (ikrl.sac.critic_features). At N = 20 baseline_her_gamma0
# solves half the grid because its learned critic undervalues the actions that reach the far targets (docs/findings.md,
# "Why N = 20 stays at half the grid"); with ee' in its input a gamma-0 critic has a function of four numbers to
# learn. baseline_kinematic (Table 9.3's settings otherwise, gamma 0.98) separates the input from the rest.
#   snakemake reports/table_6_1.csv --configfile config/thesis.yaml config/thesis_kinematic.yaml
# Results go to results/thesis_kinematic (the name below).
name: thesis_kinematic
solvers:
  n_joints: [2, 5, 10, 15, 20]
sac:
  variants: [baseline_her_gamma0_kinematic, baseline_kinematic]
  n_joints: [2, 5, 10, 15, 20]
  n_joints_by_variant: null
latent:
  experiments: []
