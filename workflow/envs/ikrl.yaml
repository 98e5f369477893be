# Software environment of every rule, for `snakemake --sw-deployment-method conda`.
# The usual path is the project's .venv (README Quickstart), where these are installed already.
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -e ../..
