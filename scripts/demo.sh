#!/usr/bin/env bash
# The README's main command: installs dependencies, builds, runs `prix demo`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
PRIX_TARGETS=prix bash scripts/build.sh  # the command only: the tests are scripts/test.sh's job
exec build/prix demo "$@"
