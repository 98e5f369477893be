#!/usr/bin/env bash
# `make test`'s two pytest passes, side by side (docs/reproducibility.md):
#   1. the whole suite on every core (pytest-xdist; tests/conftest.py groups the tests);
#   2. the numerically sensitive tests (markers numerics, learning) in one process under another CPU's
#      kernels: the environment assignments given as arguments (tests/dispatch_settings.txt's "ci" line).
# The first pass leaves a core idle while its workflow tests wait on their subprocesses and in its tail;
# the second fills that time. Its output is printed after the first pass's; the exit status is non-zero
# when either pass fails.
set -uo pipefail
cd "$(dirname "$0")/.."

second_log=$(mktemp "${TMPDIR:-/tmp}/ikrl-second-dispatch.XXXXXX.log")
trap 'rm -f "$second_log"' EXIT

echo "second pass (numerics or learning) under: $*  (its output follows the first pass's)"
env "$@" pytest -p no:cacheprovider -m "numerics or learning" >"$second_log" 2>&1 &
second=$!

pytest -n auto --dist loadgroup --no-loadscope-reorder
first_status=$?

wait "$second"
second_status=$?
echo
echo "=================== second pass, under: $* ==================="
cat "$second_log"
echo "first pass exit status $first_status, second pass exit status $second_status"
[ "$first_status" -eq 0 ] && [ "$second_status" -eq 0 ]
