#!/usr/bin/env bash
# Whole-paper benchmark against a baseline commit: each commit in its own fresh clone, empty results/,
# timed side by side (bench/side_by_side.py). Usage: bench/whole_paper.sh BASELINE [more side_by_side args]
set -euo pipefail
cd "$(dirname "$0")/.."
export OPENBLAS_NUM_THREADS=1
baseline="${1:?usage: bench/whole_paper.sh BASELINE_COMMIT [--repeats N] [--configfile ...] [--key NAME]}"
shift
exec python bench/side_by_side.py --baseline "$baseline" "$@"
