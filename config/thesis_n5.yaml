# Overlay on config/thesis.yaml: the latent and supervised rows of Table 6.1 at N = 5 (and latent_4
# with goal relabelling, latent_4_her) with
# 3 seeds, at the thesis protocol and thesis-size latent models:
#   snakemake reports/table_6_1.csv --configfile config/thesis.yaml config/thesis_n5.yaml
# Results go to results/thesis_n5 (the name below); the baseline row at every N with 10 seeds
# comes from config/thesis.yaml itself (docs/findings.md).
name: thesis_n5
solvers:
  n_joints: [5]
sac:
  variants: [latent_2, latent_4, latent_8, latent_imitation_4, super_distance, super_imitation, latent_4_her]
  n_joints: [5]
  n_joints_by_variant: null   # drops thesis.yaml's per-variant N lists: every variant at N = 5
  seeds: [0, 1, 2]
latent:
  seeds: [0, 1, 2]
  experiments:
    - {kind: vae, loss: distance, n_joints: [5], latent_dims: [2, 4, 8]}
    - {kind: vae, loss: imitation, n_joints: [5], latent_dims: [4]}
    - {kind: supervised, loss: distance, n_joints: [5]}
    - {kind: supervised, loss: imitation, n_joints: [5]}
