# Used automatically by `snakemake` run from the project root (Snakemake's workflow profile).
cores: 2
printshellcmds: true
show-failed-logs: true
rerun-incomplete: true
# A config given with --configfile replaces config/config.yaml instead of being merged into it
# (Snakemake merges nested keys otherwise, which silently mixes two configs); keys it leaves out
# take the schema's defaults.
replace-workflow-config: true
