# Overlay on config/thesis.yaml: a dress rehearsal of the whole thesis grid at tiny budgets. Every job of the real
# run (26 latent groups and 27 SAC cells with 10 seeds each, bfloat16 latent training, every evaluation, table and
# figure) runs in minutes, so what fails at the grid's size fails before a days-long run reaches it:
#   snakemake --cores 2 reports/thesis_rehearsal/table_6_1.csv publish --configfile config/thesis.yaml config/thesis_rehearsal.yaml
# Its numbers mean nothing (3 training episodes, 3 latent epochs, a 3 x 3 grid).
name: thesis_rehearsal
mlflow:
  experiment: ikrl-thesis-rehearsal

env:
  n_time_steps: 20

evaluation:
  grid_size: 3

stats:
  n_resamples: 100

ccd_runtime:
  n_targets: 10

sac:
  hyperparameters:
    n_episodes: 3
    start_buffer_size: 20
    train_iterations: 2

datasets:
  sizes: {train: 300, val: 100, test: 100}

latent:
  hyperparameters:
    vae: {num_epochs: 3, batch_size: 100, val_interval: 1}
    supervised: {num_epochs: 3, batch_size: 100, val_interval: 1}
  checkpoint_interval: 1
