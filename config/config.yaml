# The default configuration: what `snakemake --cores 2 reports/table_6_1.csv` runs.
# Sized for a laptop (2 cores). Every key is described in workflow/schemas/config.schema.yaml.
name: default
mlflow:
  experiment: ikrl-default

env:                   # Table 9.1
  segment_length: 1.0
  n_time_steps: 400
  epsilon: 0.1
  bonus: 0.0
  normalize: true

evaluation:
  grid_size: 17        # 17 x 17 polar cell centres, as in the thesis

stats:
  confidence: 0.95
  n_resamples: 10000
  seed: 0

solvers:
  variants: [ccd, fabrik, dls]
  n_joints: [2, 5, 10, 15, 20]
  budget_factor: 20

ccd_runtime:
  n_joints: [2, 5, 10, 15, 20]
  n_targets: 200
  seed: 0

figures:
  trajectory_n_joints: [2, 5, 10]

sac:
  variants: [baseline]
  n_joints: [2, 5, 10]
  seeds: [0, 1, 2]
  # The usual SAC schedule (an update every env step, batch 64) instead of the thesis's 20
  # updates per episode: far more sample-efficient, so a laptop budget reaches a good table.
  # Training episodes last 100 steps (more targets per env step); evaluation keeps env.n_time_steps.
  hyperparameters:
    schedule: step
    batch_size: 64
    n_episodes: 1000000      # the env-step budget below ends the run
    max_env_steps: 35000
    start_buffer_size: 1000
    target_entropy: auto
  train_n_time_steps: 100
  by_n_joints: {}
  log_prob_last_episodes: 50

datasets:
  sizes: {train: 5000, val: 1000, test: 1000}   # thesis: 10,000 / 2,000 / 1,000
  std: 0.2
  truncation: 0.0
  seed: 0

latent:
  # A reduced grid (thesis: 10 seeds, 5001 / 3001 epochs); see README "Configs".
  seeds: [0, 1]
  experiments:
    - {kind: vae, loss: distance, n_joints: [2, 5, 10], latent_dims: [2, 4, 8]}
    - {kind: vae, loss: imitation, n_joints: [2, 5, 10], latent_dims: [4]}
    - {kind: supervised, loss: distance, n_joints: [2, 5, 10]}
    - {kind: supervised, loss: imitation, n_joints: [2, 5, 10]}
  hyperparameters:
    vae: {num_epochs: 150, batch_size: 1024, val_interval: 10}
    supervised: {num_epochs: 150, batch_size: 1024, val_interval: 10}
