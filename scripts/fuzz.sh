#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (own build dir) and runs one:
#   scripts/fuzz.sh pickle|torch_archive|safetensors|scene_json|world_config|jpeg|navsim_case|navsim_log|gpkg_geometry|trajectories|train_config|nuscenes_tables|safe_name SECONDS [extra libFuzzer flags]
# Needs Debian's clang-14 and libfuzzer-14-dev. New inputs go to build-fuzz/corpus/<target>
# (the committed seeds in fuzz/corpus/<target> are read, never written); crashes to
# build-fuzz/crashes/<target>/. Keep each crash as a regression test (tests/io/test_fuzz_regressions.cpp;
# navsim_log and gpkg_geometry: tests/scene/test_navsim_fuzz_regressions.cpp; trajectories:
# tests/eval/test_trajectories_fuzz_regressions.cpp; train_config: tests/train/test_train_config_fuzz_regressions.cpp;
# nuscenes_tables: tests/scene/test_nuscenes_fuzz_regressions.cpp).
set -euo pipefail
target=${1:?target: pickle | torch_archive | safetensors | scene_json | world_config | jpeg | navsim_case | navsim_log | gpkg_geometry | trajectories | train_config | nuscenes_tables | safe_name}
seconds=${2:-60}
shift 2 || true
root=$(cd "$(dirname "$0")/.." && pwd)
build=${PRIX_FUZZ_BUILD:-$root/build-fuzz}
CC=${CC:-clang-14} CXX=${CXX:-clang++-14}
if [ ! -f "$build/build.ninja" ]; then
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPRIX_FUZZ=ON -DPRIX_BUILD_TESTS=OFF \
    -DCMAKE_C_COMPILER="$CC" -DCMAKE_CXX_COMPILER="$CXX" >/dev/null
fi
cmake --build "$build" -j"${PRIX_FUZZ_JOBS:-1}" --target "fuzz_$target"
mkdir -p "$build/corpus/$target" "$build/crashes/$target"
cd "$build/crashes/$target"
exec "$build/fuzz/fuzz_$target" -max_total_time="$seconds" -max_len=65536 -rss_limit_mb=2048 -timeout=10 \
  -print_final_stats=1 "$@" "$build/corpus/$target" "$root/fuzz/corpus/$target"
