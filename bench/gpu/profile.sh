#!/usr/bin/env bash
# On the GPU machine, after bench/gpu/before_after.sh has made its w/ files: Nsight Compute's full
# set on the working tree's trace kernel, one launch per mode of MODES (default "wide float") on
# the 5.7M-triangle elephant's diffuse rays, built with -lineinfo (which changes no code, only
# the line table). Writes $OUT/prof-MODE.ncu-rep, its summary (prof-MODE.txt) and its source
# page, one line per SASS instruction with executed instructions and active threads
# (prof-MODE-sass.csv): where the warps diverge. NCU_SET="--section X ..." narrows what is collected.
set -uo pipefail
OUT=${OUT:-out}; mkdir -p $OUT
cmake -S . -B build-gpu-prof -G Ninja -DCMAKE_BUILD_TYPE=Release -DQBVH16_BUILD_COMPILER=OFF -DQBVH16_CUDA=ON \
  -DCMAKE_CUDA_ARCHITECTURES=90 -DCMAKE_CUDA_FLAGS=-lineinfo >/dev/null &&
  cmake --build build-gpu-prof -j "$(nproc)" --target qbvh16_gpu_compare >$OUT/build-prof.log 2>&1 || { tail -20 $OUT/build-prof.log; exit 1; }
for mode in ${MODES:-wide float}; do
  timeout 240 ncu --clock-control none ${NCU_SET:---set full} --import-source yes -k regex:trace_kernel -c 1 -f -o $OUT/prof-$mode \
    build-gpu-prof/tests/gpu/qbvh16_gpu_compare w/refined_elephant3-$mode.qbvh16 w/refined_elephant3-diffuse.npy --repeat 1 >$OUT/prof-$mode.log 2>&1
  ncu -i $OUT/prof-$mode.ncu-rep --print-details all >$OUT/prof-$mode.txt 2>&1
  ncu -i $OUT/prof-$mode.ncu-rep --page source --csv --print-source sass >$OUT/prof-$mode-sass.csv 2>&1
done
echo done
