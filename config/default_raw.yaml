# Overlay on config/config.yaml: its latent models on Table 4.1's raw inputs (the target, the end effector, the
# joint angles) instead of the relative ones (target - ee, cos q, sin q), at the default's budget, the rest as the
# default; the SAC rows then act through those models. The question of docs/latent-models.md, "Latent-model inputs":
# does a latent model trained on the raw inputs generalise to states it has not seen? Table 5.1 answers it:
#   snakemake --cores 2 reports/default_raw/table_5_1.csv --configfile config/config.yaml config/default_raw.yaml
name: default_raw
mlflow:
  experiment: ikrl-default-raw
latent:
  hyperparameters:
    vae: {features: raw}
    supervised: {features: raw}
