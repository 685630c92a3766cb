#!/usr/bin/env bash
# On the GPU machine: the GPU kernels of an earlier commit (scratch-gpu/base, made here by
#   rm -rf scratch-gpu/base && mkdir -p scratch-gpu/base && git archive BASE | tar -x -C scratch-gpu/base)
# against the working tree (and variants in scratch-gpu/alt, alt2, alt3 if present), built
# and timed in one call on the same card; NCU_MODES="paper float"
# adds an Nsight Compute summary of each kernel on the 5.7M-triangle elephant. Needs gpu-tools/
# (tests/gpu/package_tools.sh). MODES (default "watertight paper float wide"; watertight on pairs,
# wide = watertight on wide nodes, the compiler's default, traced by builds that have it; wideN:
# the same with leaves of N quads; clusters: wide nodes with clustered leaves, format 1.4, traced
# by builds that have them) picks the files. Writes $OUT/results.txt (bench/gpu/*-before-after.txt).
set -uo pipefail
OUT=${OUT:-out}; mkdir -p $OUT
export LD_LIBRARY_PATH="$PWD/gpu-tools/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
q=gpu-tools/bin/qbvh16
MODES=${MODES:-watertight paper float wide}
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee $OUT/gpu.txt
( cmake -S . -B build-gpu -G Ninja -DCMAKE_BUILD_TYPE=Release -DQBVH16_BUILD_COMPILER=OFF -DQBVH16_CUDA=ON -DCMAKE_CUDA_ARCHITECTURES=90 >/dev/null && cmake --build build-gpu -j 8 --target qbvh16_gpu_compare >$OUT/build-new.log 2>&1 ) &
for v in base alt alt2 alt3; do [ -d scratch-gpu/$v ] && ( cd scratch-gpu/$v && cmake -S . -B build-gpu -G Ninja -DCMAKE_BUILD_TYPE=Release -DQBVH16_BUILD_COMPILER=OFF -DQBVH16_CUDA=ON -DCMAKE_CUDA_ARCHITECTURES=90 >/dev/null && cmake --build build-gpu -j 8 --target qbvh16_gpu_compare >$OUT/build-$v.log 2>&1 ) & done
mkdir -p w
pids=()
for spec in "armadillo 0" "refined_elephant 3"; do
  read -r m l <<<"$spec"
  for mode in $MODES; do
    opts=(--mode $mode); [ $mode = watertight ] && opts=(--mode watertight --nodes pairs)
    [ $mode = wide ] && opts=(--mode watertight --nodes wide)
    [ $mode = clusters ] && opts=(--mode watertight --nodes wide --leaves clusters)
    case $mode in wide[0-9]*) opts=(--mode watertight --nodes wide --leaf-size ${mode#wide}) ;; esac  # wide4: leaves of 4 quads
    $q compile gpu-tools/data/$m.off --subdivide $l "${opts[@]}" -o w/$m$l-$mode.qbvh16 -q & pids+=($!)
  done
done
wait "${pids[@]}"
first=${MODES%% *}  # the rays come from the first mode's file, the same rays for every mode
for spec in armadillo0 refined_elephant3; do
  $q rays w/$spec-$first.qbvh16 --kind camera --width 1000 --height 1000 -o w/$spec-camera.npy -q
  $q rays w/$spec-$first.qbvh16 --kind diffuse --count 1000000 --width 1000 --height 1000 -o w/$spec-diffuse.npy -q
  $q rays w/$spec-$first.qbvh16 --kind shadow --count 1000000 --width 1000 --height 1000 -o w/$spec-shadow.npy -q
done
wait
ls -la build-gpu/tests/gpu/qbvh16_gpu_compare scratch-gpu/base/build-gpu/tests/gpu/qbvh16_gpu_compare || { tail -30 $OUT/build-*.log; exit 1; }
for spec in armadillo0 refined_elephant3; do for mode in $MODES; do for kind in diffuse camera shadow; do
  any=(); [ $kind = shadow ] && any=(--any-hit)
  for v in base new alt alt2 alt3; do
    b=build-gpu/tests/gpu/qbvh16_gpu_compare; [ $v != new ] && b=scratch-gpu/$v/$b
    [ -x $b ] || continue
    [[ $mode == wide* ]] && [ $v = base ] && ! [ -f scratch-gpu/base/kernel/qbvh16/detail/wide_traversal.h ] && continue
    [ $mode = clusters ] && [ -d scratch-gpu/$v ] && ! grep -q ClusterHeaders scratch-gpu/$v/spec/qbvh16/detail/format.h && continue
    $b w/$spec-$mode.qbvh16 w/$spec-$kind.npy "${any[@]}" --label $v-$spec-$mode-$kind 2>&1 | grep RESULT | tee -a $OUT/results.txt
  done
done; done; done
for mode in ${NCU_MODES:-}; do
  timeout 120 ncu --clock-control none --section SpeedOfLight --section WarpStateStats --section SchedulerStats --section Occupancy --section LaunchStats --section InstructionStats --section MemoryWorkloadAnalysis --section SourceCounters -k regex:trace_kernel -c 1 build-gpu/tests/gpu/qbvh16_gpu_compare w/refined_elephant3-$mode.qbvh16 w/refined_elephant3-diffuse.npy --repeat 1 > $OUT/ncu-$mode.txt 2>&1
done
echo done
