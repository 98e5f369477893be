# Overlay on config/thesis.yaml: N = 20 without being handed the kinematics, at the thesis protocol, 10 seeds.
# baseline_her_gamma0_learned gives its critics the next end effector predicted by a network trained on its own
# replay data (critic_features: learned, ikrl.sac.critic_features.LearnedNextEndEffector; no forward kinematics given),
# beside baseline_her_gamma0 (the same agent, no feature) and baseline_her_gamma0_kinematic (handed FK(q + a)),
# with learning curves for every seed. baseline_her_gamma0_learned_angles: the same model on cos and sin of the
# angles after the action (SACConfig.model_input: next_angles).
#   snakemake reports/table_6_1.csv --configfile config/thesis.yaml config/thesis_n20_learned.yaml
# Results go to results/thesis_n20_learned (the name below); its archive and page: docs/results/n20-model-free.md.
name: thesis_n20_learned
solvers:
  n_joints: [20]
ccd_runtime:
  n_joints: [20]
sac:
  variants: [baseline_her_gamma0, baseline_her_gamma0_kinematic, baseline_her_gamma0_learned,
             baseline_her_gamma0_learned_angles]
  n_joints: [20]
  n_joints_by_variant: null
  # every seed's policy on a 9 x 9 grid every 50,000 env steps while it trains (changes nothing of the training)
  learning_curve: {every: 50000, grid_size: 9}
latent:
  experiments: []
