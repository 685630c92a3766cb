#!/usr/bin/env bash
# On the GPU machine (16 cores, 128 GB, one GPU): a scene of over a billion unique triangles
# compiled by qbvh16.distributed on a LocalCluster, then traced on the GPU and checked against
# the CPU runtime on a sample of rays (tests/gpu/gpu_compare.cu's RESULT line, every hit byte for
# byte).
#
#   bash bench/distributed/gpu_billion.sh OUT_DIR [compile|trace|all]
#
# Needs gpu-tools/ from tests/gpu/package_tools.sh (the program, the meshes, the package's wheel
# and Dask's wheels). The scene: CGAL's armadillo, bunny00, refined_elephant, ChineseDragon-10kv
# and fandisk_large, each subdivided QBVH16_BILLION_LEVEL times (default 6: 1,098M triangles),
# one instance each, side by side. Workers: QBVH16_BILLION_WORKERS processes (default 3) of
# QBVH16_BILLION_THREADS threads (default 5), so that at most three objects are compiled at once
# (the largest, 364M triangles, needs about 32 GB); the objects go to work-gpu/objects and are
# streamed into the linked file. bench/distributed/peak_memory.py gives each step's wall time
# and the machine's peak memory in use.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-gpu-results}
step=${2:-all}
mkdir -p "$out" work-gpu
export LD_LIBRARY_PATH="$PWD/gpu-tools/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
q=gpu-tools/bin/qbvh16
site=work-gpu/python-site
if [ ! -d "$site/qbvh16" ]; then
  python3 -m pip install -q --no-index --no-deps --no-compile --target "$site" gpu-tools/python/qbvh16-*.whl
  python3 -m pip install -q --no-index --find-links gpu-tools/wheels --target "$site" distributed
fi
export PYTHONPATH="$PWD/$site"
export PATH="$PWD/gpu-tools/bin:$PATH"
scene=work-gpu/billion.qbvh16
level=${QBVH16_BILLION_LEVEL:-6}
if [ "$step" != trace ]; then
  python3 bench/distributed/workers.py --subdivide "$level" --meshes gpu-tools/data \
    --models armadillo bunny00 refined_elephant ChineseDragon-10kv fandisk_large --describe work-gpu/billion.json
  rm -rf work-gpu/objects "$scene"
  python3 bench/distributed/peak_memory.py compile python3 -m qbvh16.distributed work-gpu/billion.json -o "$scene" \
    --workers "${QBVH16_BILLION_WORKERS:-3}" --threads-per-worker "${QBVH16_BILLION_THREADS:-5}" \
    --work-dir work-gpu/objects | tee -a "$out/results.txt"
  rm -rf work-gpu/objects
  $q info "$scene" --json >"$out/billion.info.json"
  python3 -c "import json; j = json.load(open('$out/billion.info.json')); print('SCENE triangles=%d bytes=%d objects=%d' % (j['triangles'], j['bytes_total'], len(j['objects'])))" | tee -a "$out/results.txt"
fi
if [ "$step" != compile ]; then
  cmake -S . -B build-gpu -G Ninja -DCMAKE_BUILD_TYPE=Release -DQBVH16_BUILD_COMPILER=OFF -DQBVH16_CUDA=ON \
    -DCMAKE_CUDA_ARCHITECTURES=90 >"$out/configure.log"
  cmake --build build-gpu -j "$(nproc)" --target qbvh16_gpu_compare >"$out/build.log"
  for kind in camera diffuse shadow; do
    rays=work-gpu/billion-$kind.npy
    case $kind in
      camera) python3 bench/distributed/peak_memory.py rays-$kind $q rays "$scene" --kind camera --width 1000 --height 1000 -o "$rays" -q ;;
      *) python3 bench/distributed/peak_memory.py rays-$kind $q rays "$scene" --kind "$kind" --count 1000000 --width 1000 --height 1000 -o "$rays" -q ;;
    esac | tee -a "$out/results.txt"
    any=(); [ "$kind" = shadow ] && any=(--any-hit)
    python3 bench/distributed/peak_memory.py compare-$kind build-gpu/tests/gpu/qbvh16_gpu_compare "$scene" "$rays" \
      "${any[@]}" --label "billion-$kind" >"$out/billion-$kind.log" 2>&1 || true
    grep "RESULT\|PEAK" "$out/billion-$kind.log" | tee -a "$out/results.txt"
  done
fi
