#!/usr/bin/env bash
# Whole-paper benchmark: see bench/whole_paper.py.
set -euo pipefail
cd "$(dirname "$0")/.."
export OPENBLAS_NUM_THREADS=1
exec python bench/whole_paper.py "$@"
