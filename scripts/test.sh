#!/usr/bin/env bash
# The README's test command: installs dependencies, builds everything, runs the whole suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
start=$(date +%s)
bash scripts/build.sh
echo "[test] build took $(( $(date +%s) - start )) s"
cd build
# Tests run two at a time on 2 cores: spinning OpenMP threads would starve each other.
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
ctest --output-on-failure -j "${PRIX_TEST_JOBS:-2}"
