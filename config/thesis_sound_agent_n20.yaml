# Overlay on config/thesis.yaml: the sound agent's VAE rows at N = 20, where baseline_her_gamma0 solves half the
# grid. config/thesis.yaml trains VAEs up to N = 15 (as the thesis did), so this config trains the four VAE
# groups at N = 20 at the thesis's size and settings (Table 9.2, Table 4.1's raw inputs, 10 model seeds, Table 5.1
# selecting over them) and trains every VAE row with goal relabelling and gamma 0 (`<row>_her_gamma0`) on them,
# beside baseline_her_gamma0. The supervised rows at N = 20 are config/thesis_sound_agent.yaml's (on the thesis's
# own N = 20 supervised models). 10 SAC seeds, Table 9.3 and Alg. 1's schedule, learning curves for every seed.
#   snakemake reports/table_6_1.csv publish --configfile config/thesis.yaml config/thesis_sound_agent_n20.yaml
# Results go to results/thesis_sound_agent_n20 (the name below); config/thesis_sound_agent_kinematic.yaml reuses
# its Table 5.1.
name: thesis_sound_agent_n20
solvers:
  n_joints: [20]
ccd_runtime:
  n_joints: [20]
sac:
  variants: [baseline_her_gamma0, latent_2_her_gamma0, latent_4_her_gamma0, latent_8_her_gamma0,
             latent_imitation_4_her_gamma0]
  n_joints: [20]
  n_joints_by_variant: null   # drops thesis.yaml's per-variant N lists: every variant at N = 20
  # every seed's policy on a 9 x 9 grid every 50,000 env steps while it trains (changes nothing of the training)
  learning_curve: {every: 50000, grid_size: 9}
latent:
  experiments:
    - {kind: vae, loss: distance, n_joints: [20], latent_dims: [2, 4, 8]}
    - {kind: vae, loss: imitation, n_joints: [20], latent_dims: [4]}
