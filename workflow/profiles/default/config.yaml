# Used automatically by `snakemake` run from the project root (Snakemake's workflow profile).
cores: 2
printshellcmds: true
show-failed-logs: true
rerun-incomplete: true
