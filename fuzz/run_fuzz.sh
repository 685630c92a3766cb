#!/usr/bin/env bash
# Builds the loader fuzzer with clang (libFuzzer + AddressSanitizer + UBSan) and runs it, seeded
# with the committed test vectors (spec/vectors/) and the corpus kept in fuzz/corpus/.
#   fuzz/run_fuzz.sh [SECONDS]     (default 60; 0 only replays the corpus)
# QBVH16_FUZZ_RUNS=N stops after N executions instead (SECONDS then only bounds the time).
# The dictionary fuzz/dict/loader.dict holds the header's magic, section types and odd values.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
mkdir -p build-fuzz fuzz/corpus/loader
# The runtime with its baseline ray loop only (QBVH16_CPU_ISA=sse2 builds trace_batch.cpp once).
clang++ -std=c++17 -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -ffp-contract=off \
  -DQBVH16_CPU_ISA=sse2 -Ispec -Ikernel -Iruntime-cpu/include -Iruntime-cpu/src fuzz/fuzz_loader.cpp spec/src/crc32.cpp \
  runtime-cpu/src/file_buffer.cpp spec/src/file_check.cpp runtime-cpu/src/scene.cpp runtime-cpu/src/aligned_block.cpp \
  runtime-cpu/src/instruction_sets.cpp runtime-cpu/src/trace_batch.cpp -o build-fuzz/fuzz_loader
seeds=(spec/vectors)
if [ "$seconds" = 0 ]; then
  build-fuzz/fuzz_loader -runs=0 fuzz/corpus/loader "${seeds[@]}"
else
  # New inputs go to build-fuzz/new (not committed); merge the interesting ones by hand.
  mkdir -p build-fuzz/new
  runs=()
  [ -z "${QBVH16_FUZZ_RUNS:-}" ] || runs=(-runs="$QBVH16_FUZZ_RUNS")
  build-fuzz/fuzz_loader -max_total_time="$seconds" ${runs[@]+"${runs[@]}"} -max_len=65536 -timeout=10 \
    -rss_limit_mb=2048 -dict=fuzz/dict/loader.dict -print_final_stats=1 -artifact_prefix=build-fuzz/loader- \
    build-fuzz/new fuzz/corpus/loader "${seeds[@]}"
fi
