#!/usr/bin/env bash
# The README's main command: installs dependencies, builds, runs `prix demo`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
exec build/prix demo "$@"
