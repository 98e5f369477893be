# The thesis's grid (docs/thesis.md §6): the full benchmark. Meant for a cluster
# (profiles/slurm); stages arrive as their issues land.
name: thesis
mlflow:
  experiment: ikrl-thesis

env:                   # Table 9.1
  segment_length: 1.0
  n_time_steps: 400
  epsilon: 0.1
  bonus: 0.0
  normalize: true

evaluation:
  grid_size: 17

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
  n_targets: 1000
  seed: 0

figures:
  trajectory_n_joints: [2, 5, 10, 15, 20]

sac:                   # Table 9.3 and Alg. 1's schedule, 10 seeds (docs/thesis.md §6)
  variants: [baseline, latent_2, latent_4, latent_8, latent_imitation_4, super_distance, super_imitation]
  n_joints: [2, 5, 10, 15, 20]
  n_joints_by_variant:   # docs/thesis.md §6: SAC + VAE up to N = 15, SAC + supervised up to N = 10
    latent_2: [2, 5, 10, 15]
    latent_4: [2, 5, 10, 15]
    latent_8: [2, 5, 10, 15]
    latent_imitation_4: [2, 5, 10, 15]
    super_distance: [2, 5, 10]
    super_imitation: [2, 5, 10]
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  hyperparameters:
    schedule: episode
    n_episodes: 5000
    train_iterations: 20
    batch_size: 32
    buffer_size: 50000
    start_buffer_size: 1000
    lr_q: 0.001
    lr_actor: 0.0005
    lr_alpha: 0.001
    init_alpha: 0.01
    gamma: 0.98
    tau: 0.01
    target_entropy: -40.0
    actor_hidden: [128, 128]
    critic_hidden: [128, 128]
    latent_scale: 1.0    # the latent action is the policy's tanh output, as in the thesis's LatentActor
  log_prob_last_episodes: 50
  checkpoint_interval: 250   # a resume state every 250 episodes (~30-60 s of work): a preempted job loses at most that

datasets:              # Sec. 4.5: TargetGaussian, std 0.2, no truncation
  sizes: {train: 10000, val: 2000, test: 1000}
  std: 0.2
  truncation: 0.0
  seed: 0

latent:                # docs/thesis.md §6; Table 9.2 (LatentConfig.thesis fills in the rest)
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  experiments:
    - {kind: vae, loss: distance, n_joints: [2, 5, 10, 15], latent_dims: [2, 4, 8]}
    - {kind: vae, loss: imitation, n_joints: [2, 5, 10, 15], latent_dims: [4]}
    - {kind: supervised, loss: distance, n_joints: [2, 5, 10, 15, 20]}
    - {kind: supervised, loss: imitation, n_joints: [2, 5, 10, 15, 20]}
  hyperparameters:
    # features raw = Table 4.1's inputs; at N >= 10 such models do not generalise (docs/latent-models.md,
    # "Latent-model inputs"); `features: relative` in both lines gives models that do.
    # precision bfloat16: the matmuls under CPU autocast (float32 weights, losses, Adam): an epoch at this size
    # costs half on a CPU with bfloat16 units, at a validation loss within float32's seed-to-seed spread
    # (docs/benchmarks.md); on a CPU without them, set float32 (emulated bfloat16 is slower).
    vae: {num_epochs: 5001, learning_rate: 0.003, batch_size: 2096, val_interval: 5, features: raw, precision: bfloat16}
    supervised: {num_epochs: 3001, learning_rate: 0.0015, batch_size: 2096, val_interval: 5, features: raw,
                 precision: bfloat16}
  checkpoint_interval: 500   # a resume state every 500 epochs
  # Seed after seed in each group's job: at batch 2,096 in bfloat16 stacking the seeds (vmap) is slower per
  # seed than training them one at a time (VAE 0.099 vs 0.070 s an epoch, regressor 0.089 vs 0.054 at N = 5;
  # docs/benchmarks.md). The same weights either way.
  batching: sequential
