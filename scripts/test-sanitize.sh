#!/usr/bin/env bash
# The whole suite built with AddressSanitizer + UndefinedBehaviorSanitizer (own build dir,
# build-sanitize/), then run. Any report fails it. Usage: bash scripts/test-sanitize.sh [ctest args]
# Takes about an hour on 2 cores (an ASan build of everything, tests ~2-3x slower).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
dir=${PRIX_SANITIZE_BUILD:-build-sanitize}
if [ ! -f "$dir/build.ninja" ]; then
  cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPRIX_SANITIZE="address,undefined"
fi
cmake --build "$dir" -j "${PRIX_JOBS:-$(nproc)}"
cd "$dir"
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
# halt on the first report of either sanitizer, so a finding fails its test. LibTorch is not
# instrumented: leaks inside it at exit are not ours (detect_leaks=0); libprix_tensor.so carries its
# own copy of the torch-free libraries next to the executable's, which ASan's ODR check would
# report on dlopen although nothing is shared between the two (tensor_module.h).
export ASAN_OPTIONS=${ASAN_OPTIONS:-halt_on_error=1:detect_leaks=0:detect_odr_violation=0:abort_on_error=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
ctest --output-on-failure -j "${PRIX_TEST_JOBS:-2}" --timeout 3600 "$@"
