# Overlay on config/thesis.yaml: the sound agent with the kinematic critic acting through the thesis's latent
# models at large N. Every latent and supervised row with goal relabelling, gamma 0 and the kinematic critic
# (`<row>_her_gamma0_kinematic`) at N = 15 and 20, beside baseline_her_gamma0_kinematic: does a critic that
# learns well change what a latent model costs or buys where the model-free critic struggles? 5 SAC seeds,
# Table 9.3 and Alg. 1's schedule, learning curves for every seed.
#   snakemake reports/table_6_1.csv publish --configfile config/thesis.yaml config/thesis_sound_agent_kinematic.yaml
# The latent models are reused, not retrained (latent.selection_from): the VAEs at N = 15 and the supervised
# models at N = 15 and 20 from config/thesis.yaml's Table 5.1, the VAEs at N = 20 from
# config/thesis_sound_agent_n20.yaml's; the workflow refuses the config before any job until both tables and
# the checkpoints they name exist in the same project directory. Results go to
# results/thesis_sound_agent_kinematic (the name below).
name: thesis_sound_agent_kinematic
solvers:
  n_joints: [15, 20]
ccd_runtime:
  n_joints: [15, 20]
sac:
  variants: [baseline_her_gamma0_kinematic, latent_2_her_gamma0_kinematic, latent_4_her_gamma0_kinematic,
             latent_8_her_gamma0_kinematic, latent_imitation_4_her_gamma0_kinematic,
             super_distance_her_gamma0_kinematic, super_imitation_her_gamma0_kinematic]
  n_joints: [15, 20]
  n_joints_by_variant: null   # drops thesis.yaml's per-variant N lists: every variant at N = 15 and 20
  seeds: [0, 1, 2, 3, 4]
  # every seed's policy on a 9 x 9 grid every 50,000 env steps while it trains (changes nothing of the training)
  learning_curve: {every: 50000, grid_size: 9}
latent:
  experiments: []
  selection_from: [thesis, thesis_sound_agent_n20]
