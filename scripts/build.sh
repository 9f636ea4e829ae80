#!/usr/bin/env bash
# Configures and builds prix into build/ (Release-ish, Ninja). Extra args go to CMake.
# PRIX_TARGETS="prix" builds only those targets (the demo needs no test binaries).
set -euo pipefail
cd "$(dirname "$0")/.."
JOBS=${PRIX_JOBS:-$(nproc)}
if [ ! -f build/build.ninja ]; then
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo "$@"
fi
cmake --build build -j "$JOBS" ${PRIX_TARGETS:+--target $PRIX_TARGETS}
