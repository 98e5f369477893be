# A tiny configuration for the tests: every stage runs, in seconds.
name: smoke
mlflow:
  experiment: ikrl-smoke

env:
  n_time_steps: 100

evaluation:
  grid_size: 5

stats:
  n_resamples: 1000

solvers:
  variants: [ccd, fabrik, dls]
  n_joints: [3]

ccd_runtime:
  n_joints: [2, 3]
  n_targets: 10

figures:
  trajectory_n_joints: [3]

sac:
  # one row per actor kind (plain, a VAE decoder, a supervised regressor), one per dataset kind (distance loss:
  # positions; imitation loss: actions): every stage's code path; the other thesis rows differ in numbers only
  variants: [baseline, latent_4, super_imitation]
  n_joints: [2]
  seeds: [0, 1]
  hyperparameters:
    schedule: step
    n_episodes: 4
    start_buffer_size: 100
  log_prob_last_episodes: 2
  learning_curve: {every: 100}   # the evaluation's 5 x 5 grid

datasets:
  sizes: {train: 200, val: 100, test: 100}

latent:
  seeds: [0, 1]
  experiments:
    - {kind: vae, loss: distance, n_joints: [2], latent_dims: [4]}
    - {kind: supervised, loss: imitation, n_joints: [2]}
  hyperparameters:
    vae: {num_epochs: 6, batch_size: 100, val_interval: 2, features: relative}      # as config.yaml
    supervised: {num_epochs: 6, batch_size: 100, val_interval: 2, features: relative}
