# Overlay on config/config.yaml: goal relabelling (baseline_her), a myopic critic (baseline_gamma0) and both
# (baseline_her_gamma0) beside the baseline at the default config's budget, N = 2 / 5 / 10, seeds 0-2
# (docs/findings.md, "Goal relabelling (HER) at the default budget"):
#   snakemake reports/table_6_1.csv --configfile config/config.yaml config/default_her.yaml
name: default_her
sac:
  variants: [baseline, baseline_her, baseline_gamma0, baseline_her_gamma0]
  hyperparameters:
    gamma: 0.98   # Table 9.3's, which the default config had when this comparison was made (it now has 0)
latent:
  experiments: []
