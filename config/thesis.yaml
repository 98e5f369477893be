# The thesis's grid (FACTS §6): the full benchmark. Meant for a cluster
# (workflow/profiles/slurm); stages arrive as their issues land.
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
