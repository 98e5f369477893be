# The default configuration: what `snakemake --cores 2 reports/table_6_1.csv` runs.
# Sized for a laptop (2 cores). Every key is described in workflow/schemas/config.schema.yaml.
name: default
mlflow:
  experiment: ikrl-default
# default: each library picks its fastest kernels for this CPU (another CPU kind gives other per-seed numbers);
# pinned: MKL on its one code path for every x86-64 CPU, MKL_CBWR=COMPATIBLE (docs/reproducibility.md).
kernels: default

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
  # Every variant of Table 6.1 (docs/thesis.md §6: the thesis ran the VAE ones up to N = 15, the
  # supervised ones up to N = 10, the baseline up to 20; this laptop config stops at 10).
  # baseline_her: the baseline with hindsight goal relabelling (not in the thesis; docs/findings.md, "Goal relabelling").
  variants: [baseline, baseline_her, latent_2, latent_4, latent_8, latent_imitation_4, super_distance, super_imitation]
  n_joints: [2, 5, 10]
  seeds: [0, 1, 2]
  # The usual off-policy schedule (an update every few env steps) instead of the thesis's
  # 20 updates per episode: far more sample-efficient, so a laptop budget reaches a table.
  # The 3 seeds of a (variant, N) train as one population (one job, batched), so 24 jobs must fit
  # ~20 minutes of 2 cores: one update of 128 transitions every 4 env steps, 45,000 env steps per
  # run (~11,000 updates; measured 82-137 s a population job at 7617d22). Training episodes
  # last 100 steps (more targets per env step); evaluation keeps env.n_time_steps.
  hyperparameters:
    schedule: step
    update_every: 4
    batch_size: 128
    n_episodes: 1000000      # the env-step budget below ends the run
    max_env_steps: 45000
    start_buffer_size: 1000
    target_entropy: auto
    # A myopic critic (Table 9.3: 0.98). The reward is the distance after the action, so closing it
    # now is nearly optimal for reaching, and gamma 0 learns it far faster: at this budget it lifts the
    # baseline at every N (config/default_her.yaml compares them: docs/results/default_her.md).
    gamma: 0.0
    latent_scale: 2.0        # LatentActor: z = 2 tanh(u), +-2 prior std (N = 2: 0.80 of the grid vs 0.72 with 1)
  train_n_time_steps: 100
  # Each seed's policy evaluated on a 9 x 9 grid every 4,500 env steps while it trains (10 points a run):
  # the figures fig_sac_*_solved_ratio.png (solved ratio against env steps). Changes nothing of the training.
  learning_curve: {every: 4500, grid_size: 9}
  # N = 2 stops at 27,000 env steps: the baseline's and baseline_her's learning curves reach 0.95-1.00 of the
  # grid by then (docs/findings.md, "Learning curves"), and stopping there saves 40 % of an N = 2 run.
  by_n_joints:
    2: {max_env_steps: 27000}
  log_prob_last_episodes: 50

datasets:
  sizes: {train: 5000, val: 1000, test: 1000}   # thesis: 10,000 / 2,000 / 1,000
  std: 0.2
  truncation: 0.0
  seed: 0

latent:
  # A reduced grid (thesis: 10 seeds, 5001 / 3001 epochs); see docs/configs.md. One seed: the
  # 30-minute budget goes to the decoders' quality (epochs) rather than to a choice among seeds.
  seeds: [0]
  experiments:
    - {kind: vae, loss: distance, n_joints: [2, 5, 10], latent_dims: [2, 4, 8]}
    - {kind: vae, loss: imitation, n_joints: [2, 5, 10], latent_dims: [4]}
    - {kind: supervised, loss: distance, n_joints: [2, 5, 10]}
    - {kind: supervised, loss: imitation, n_joints: [2, 5, 10]}
  hyperparameters:
    # batch 256: 20 updates per epoch of 5,000 samples (the thesis: ~5 of 2,096 per epoch,
    # over 5,001 epochs); 100 epochs = 2,000 updates, ~10 s a run.
    # features "relative" (target - ee, cos q, sin q), not Table 4.1's raw inputs: with raw
    # angles the models at N >= 5 learn little in this budget, at N = 10 nothing that generalises
    # (docs/latent-models.md, "Latent-model inputs"). `features: raw` is the thesis's.
    vae: {num_epochs: 100, batch_size: 256, val_interval: 5, features: relative}
    supervised: {num_epochs: 100, batch_size: 256, val_interval: 5, features: relative}
