# Set-up and the two everyday commands. Everything runs inside .venv.
#   make report   set up, then build reports/table_6_1.csv and the figures (default config)
#   make test     set up, then lint the code (ruff), type-check it (mypy over src/) and lint the workflow (snakefmt,
#                 snakemake --lint under every config), run the test suite, then its numerically sensitive tests
#                 again under another kernel dispatch
#   make lint     the same checks without the suite
#   make benchmark set up, then time the environment and the solvers (benchmarks/; the other
#                 bench_*.py, analyses/ and tools/ run alone: docs/benchmarks.md)
PYTHON ?= python3
VENV ?= .venv
CONFIG ?= config/config.yaml
# Rules call the `ikrl` command: put the venv first on PATH for Snakemake and its jobs.
export PATH := $(abspath $(VENV))/bin:$(PATH)

.PHONY: setup report test lint benchmark mlflow-ui clean

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 11) and "ikrl needs Python >= 3.11")'
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet -e ".[dev]"
	touch $@

report: setup
	ikrl check-config $(CONFIG)
	snakemake --cores 2 reports/table_6_1.csv --configfile $(CONFIG)

# The tests start with the code's lint and format check (ruff, configured in pyproject.toml):
# `ruff format .` fixes the format, `ruff check --fix .` what ruff can fix; then the workflow's format
# (snakefmt; `snakefmt Snakefile workflow/rules` fixes it) and `snakemake --lint` under every committed config,
# an overlay on its base (tests/lint_workflow.py, one process: ~10 CPU-seconds). The suite runs on every
# core (pytest-xdist; tests/conftest.py keeps each file's tests, and the tests that share the smoke
# run, on one worker). One worker per core: a spare one was 36 s faster here but starved the in-process
# learning tests to their time limits. Plain `pytest` runs the suite
# in one process.
# Beside it, the numerically sensitive tests (markers numerics, learning) a second time under another CPU's
# kernels, in one process: the line of tests/dispatch_settings.txt marked "ci" (docs/reproducibility.md). A
# test that passes only on one CPU's MKL / ATen code path fails there. tests/run_suite.sh runs the two
# passes side by side (the second fills the core the first leaves idle) and prints the second's output after.
HASH := \#
SECOND_DISPATCH := $(shell sed -n '/$(HASH) ci:/s/[[:space:]]*$(HASH).*//p' tests/dispatch_settings.txt)
WORKFLOW_FILES := Snakefile workflow/rules
test: setup
	ruff check .
	ruff format --check .
	snakefmt --check $(WORKFLOW_FILES)
	mypy
	python tests/lint_workflow.py
	tests/run_suite.sh $(SECOND_DISPATCH)

# The checks of `make test` without the suite. The type check is mypy over src/ (configured in pyproject.toml;
# ~18 CPU-seconds without a cache on a 2-vCPU AMD EPYC of family 26).
lint: setup
	ruff check .
	ruff format --check .
	snakefmt --check $(WORKFLOW_FILES)
	python tests/lint_workflow.py
	mypy

benchmark: setup
	python benchmarks/bench_env.py
	python benchmarks/bench_solvers.py

mlflow-ui: setup
	mlflow ui --backend-store-uri sqlite:///mlflow.db --host 127.0.0.1 --port 5000

clean:
	rm -rf results logs .snakemake reports/*/ reports/table_6_1.csv
