#!/usr/bin/env bash
# Builds the importer fuzzer with clang (libFuzzer + AddressSanitizer + UBSan) and runs it on
# each input format in turn, one at a time, seeded with fuzz/corpus/import-<ext>/.
#   fuzz/run_fuzz_import.sh [SECONDS] [EXT...]
# SECONDS per format (default 60; 0 only replays the corpora); EXT out of
# obj ply off stl gltf glb drc (default: all of them). Our importer sources (compiler/import/)
# are instrumented; OpenMesh, Draco, CGAL's GMP/MPFR and the C++ library are Debian's,
# uninstrumented. QBVH16_FUZZ_RUNS=N stops each format after N executions instead (SECONDS then
# only bounds the time). Each format has its dictionary, fuzz/dict/<ext>.dict.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
shift || true
formats=("$@")
[ ${#formats[@]} -gt 0 ] || formats=(obj ply off stl gltf glb drc)

common=(-std=c++17 -g -O1 -fno-sanitize-recover=all -ffp-contract=off)
out=build-fuzz/import
mkdir -p "$out"
# Rebuild an object when its source, any header of compiler/import/ or this script is newer.
objects=()
pids=()
for src in compiler/import/*.cpp fuzz/fuzz_import.cpp; do
  obj="$out/$(basename "${src%.cpp}").o"
  objects+=("$obj")
  stale=0
  [ -e "$obj" ] || stale=1
  for dep in "$src" compiler/import/*.h "$0"; do [ "$dep" -nt "$obj" ] && stale=1; done
  if [ $stale = 1 ]; then
    clang++ "${common[@]}" -fsanitize=fuzzer-no-link,address,undefined -Icompiler/import \
      -c "$src" -o "$obj" &
    pids+=($!)
  fi
done
for pid in ${pids[@]+"${pids[@]}"}; do wait "$pid"; done  # fails the script if a compile failed
clang++ "${common[@]}" -fsanitize=fuzzer,address,undefined "${objects[@]}" -lOpenMeshCore -ldraco -lmpfr -lgmp \
  -o build-fuzz/fuzz_import

# Leaks inside the uninstrumented libraries, if any, are listed there (see fuzz/README.md).
export LSAN_OPTIONS="suppressions=$PWD/fuzz/lsan_import.supp:print_suppressions=0${LSAN_OPTIONS:+:$LSAN_OPTIONS}"
limits=(-timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=2048)
for ext in "${formats[@]}"; do
  corpus=fuzz/corpus/import-$ext
  [ -d "$corpus" ] || { echo "no corpus $corpus" >&2; exit 2; }
  echo "=== import-$ext ==="
  if [ "$seconds" = 0 ]; then
    QBVH16_FUZZ_EXT=$ext build-fuzz/fuzz_import -runs=0 "${limits[@]}" "$corpus"
  else
    # New inputs go to build-fuzz/new-import-<ext> (not committed); merge good ones by hand.
    mkdir -p "build-fuzz/new-import-$ext"
    runs=()
    [ -z "${QBVH16_FUZZ_RUNS:-}" ] || runs=(-runs="$QBVH16_FUZZ_RUNS")
    QBVH16_FUZZ_EXT=$ext build-fuzz/fuzz_import -max_total_time="$seconds" ${runs[@]+"${runs[@]}"} \
      -max_len=16384 -dict="fuzz/dict/$ext.dict" -print_final_stats=1 "${limits[@]}" \
      -artifact_prefix="build-fuzz/import-$ext-" "build-fuzz/new-import-$ext" "$corpus"
  fi
done
