#!/bin/sh
# device_compare.sh FILE.qbvh16... - on a GPU machine with nvcc but without the tools' packages:
# builds qbvh16_pathtrace_compare from the runtimes' sources with nvcc alone (the project's
# bit-exact flags) and checks each file's CUDA image against the CPU's, bit for bit.
# Environment: PT_ARGS="WIDTH HEIGHT PASSES CPU_THREADS" (default 1024 768 16 0), PT_BUILD (a folder).
set -eu
cd "$(dirname "$0")/../.."
build=${PT_BUILD:-build-pt-device}
mkdir -p "$build"
exe="$build/qbvh16_pathtrace_compare"
nvcc -O3 -std=c++17 -arch=sm_90 -fmad=false --prec-div=true --prec-sqrt=true --ftz=false \
  -Xcompiler=-O2,-ffp-contract=off,-fno-fast-math -DQBVH16_PATHTRACE_CUDA=1 \
  -Ispec -Ikernel -Iruntime-cpu/include -Iruntime-cuda/include -Icli -Ibench/pathtrace \
  runtime-cpu/src/*.cpp runtime-cuda/src/device_scene.cu cli/rays.cpp \
  bench/pathtrace/pathtrace_cpu.cpp bench/pathtrace/pathtrace_cuda.cu bench/pathtrace/device_compare.cu \
  -o "$exe"
status=0
for f in "$@"; do
  # shellcheck disable=SC2086  # PT_ARGS holds several words on purpose
  "$exe" "$f" ${PT_ARGS:-1024 768 16 0} || status=1
done
exit "$status"
