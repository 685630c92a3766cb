#!/usr/bin/env bash
# On the GPU machine, the shortest useful call (a few minutes of device time): armadillo (52k)
# and its subdivision (832k), wide / watertight pairs / float, camera, diffuse and shadow rays;
# each run also compares every hit with the CPU's.
# Needs gpu-tools/ (tests/gpu/package_tools.sh, made from this tree). Prints one line a run:
# label, hits, differing hits, Mrays/s, bytes/triangle.
cd "$(dirname "$0")/../.."
start=$(date +%s)
export LD_LIBRARY_PATH="$PWD/gpu-tools/lib"
q=gpu-tools/bin/qbvh16
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
( cmake -S . -B build-gpu -G Ninja -DCMAKE_BUILD_TYPE=Release -DQBVH16_BUILD_COMPILER=OFF -DQBVH16_CUDA=ON -DCMAKE_CUDA_ARCHITECTURES=90 >/dev/null && cmake --build build-gpu -j 16 --target qbvh16_gpu_compare >/tmp/build.log 2>&1 ) &
mkdir -p w
for l in 0 2; do
  $q compile gpu-tools/data/armadillo.off --subdivide $l --mode watertight --nodes wide -o w/a$l-wide.qbvh16 -q &
  $q compile gpu-tools/data/armadillo.off --subdivide $l --mode watertight --nodes pairs -o w/a$l-pairs.qbvh16 -q &
  $q compile gpu-tools/data/armadillo.off --subdivide $l --mode float -o w/a$l-float.qbvh16 -q &
done
wait
for l in 0 2; do
  $q rays w/a$l-float.qbvh16 --kind camera --width 1000 --height 1000 -o w/a$l-camera.npy -q
  for k in diffuse shadow; do $q rays w/a$l-float.qbvh16 --kind $k --count 1000000 -o w/a$l-$k.npy -q; done
done
echo "built and generated after $(( $(date +%s) - start )) s"; tail -3 /tmp/build.log
b=build-gpu/tests/gpu/qbvh16_gpu_compare
for l in 0 2; do for k in diffuse camera shadow; do for m in wide pairs float; do
  any=(); [ $k = shadow ] && any=(--any-hit)
  timeout 40 $b w/a$l-$m.qbvh16 w/a$l-$k.npy "${any[@]}" --label a$l-$m-$k 2>&1 | grep RESULT | sed 's/gpu="[^"]*" //' | awk '{print $2, $4, $5, $7, $NF}'
done; done; done
echo "done after $(( $(date +%s) - start )) s"
