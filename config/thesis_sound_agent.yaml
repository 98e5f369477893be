# Overlay on config/thesis.yaml: the thesis's question asked of a sound agent. Do latent action models still help
# SAC at large N once its critic learns well? Every latent and supervised row with goal relabelling and gamma 0
# (`<row>_her_gamma0`, as baseline_her_gamma0 sets them) on the latent models config/thesis.yaml's run selected in
# its Table 5.1 (latent.selection_from: reused, not retrained), beside the matching baselines at every N:
# baseline_her_gamma0, the same with the kinematic critic, and the attributions baseline_gamma0 (gamma 0 alone)
# and baseline_kinematic (the kinematic critic at Table 9.3's gamma). 10 seeds, Table 9.3 and Alg. 1's schedule,
# learning curves for every seed.
#   snakemake reports/table_6_1.csv --configfile config/thesis.yaml config/thesis_sound_agent.yaml
# The latent rows need reports/thesis/table_5_1.csv and the checkpoints it names (config/thesis.yaml's run, in
# the same project directory): the workflow refuses the config before any job until they exist. The baseline
# rows need nothing of it. Results go to results/thesis_sound_agent (the name below).
name: thesis_sound_agent
solvers:
  n_joints: [2, 5, 10, 15, 20]
sac:
  variants: [baseline_her_gamma0, baseline_her_gamma0_kinematic, baseline_gamma0, baseline_kinematic,
             latent_2_her_gamma0, latent_4_her_gamma0, latent_8_her_gamma0, latent_imitation_4_her_gamma0,
             super_distance_her_gamma0, super_imitation_her_gamma0]
  n_joints: [2, 5, 10, 15, 20]
  # The latent rows where the thesis's agent failed: the VAE rows at N = 10 and 15 (config/thesis.yaml trains
  # VAEs up to N = 15), the supervised rows at N = 10 and 20 (it trains supervised models up to N = 20).
  n_joints_by_variant:
    latent_2: null           # config/thesis.yaml's entries, dropped: its rows are not trained here
    latent_4: null
    latent_8: null
    latent_imitation_4: null
    super_distance: null
    super_imitation: null
    latent_2_her_gamma0: [10, 15]
    latent_4_her_gamma0: [10, 15]
    latent_8_her_gamma0: [10, 15]
    latent_imitation_4_her_gamma0: [10, 15]
    super_distance_her_gamma0: [10, 20]
    super_imitation_her_gamma0: [10, 20]
  # every seed's policy on a 9 x 9 grid every 50,000 env steps while it trains (changes nothing of the training)
  learning_curve: {every: 50000, grid_size: 9}
latent:
  experiments: []
  selection_from: thesis
