#!/usr/bin/env bash
# On the GPU machine: builds the runtimes with its own CUDA, generates scenes and rays with the
# carried qbvh16 program (tests/gpu/package_tools.sh), traces every ray set with both runtimes
# and compares the hits byte for byte. Any differing hit fails the run, printed with its ray.
#
#   tests/gpu/run_gpu_checks.sh [OUT_DIR]     (OUT_DIR defaults to gpu-results)
#
# Cases: CGAL armadillo and bunny00, refined_elephant subdivided to 5.7M triangles; paper,
# watertight (wide nodes, the default; and "--nodes pairs") and float modes; 1M camera, 1M diffuse bounce, 1M shadow (any-hit) and 1M edge/vertex rays each.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-gpu-results}
mkdir -p "$out/logs" work-gpu

cmake -S . -B build-gpu -G Ninja -DCMAKE_BUILD_TYPE=Release -DQBVH16_BUILD_COMPILER=OFF -DQBVH16_CUDA=ON \
  -DCMAKE_CUDA_ARCHITECTURES=90 >"$out/logs/configure.log"
cmake --build build-gpu -j "$(nproc)" >"$out/logs/build.log"
compare=build-gpu/tests/gpu/qbvh16_gpu_compare

export LD_LIBRARY_PATH="$PWD/gpu-tools/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
q=gpu-tools/bin/qbvh16
(nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader || true) | tee "$out/gpu.txt"

# QBVH16_GPU_SCENES="mesh levels [compile options];..." narrows the run (a short lease); default:
# all. Compile options, e.g. "--frame always", tag the scene's name; "a+b+c levels" is the
# side-by-side scene of those models. QBVH16_GPU_MODES="paper float" narrows the modes.
IFS=';' read -r -a scenes <<<"${QBVH16_GPU_SCENES:-armadillo 0;armadillo 0 --nodes pairs;bunny00 0;refined_elephant 3}"
failed=0
: >"$out/results.txt"
# The committed vectors of spec/vectors/ first: the GPU's hits against the committed ones.
if ! $compare --golden spec/vectors >"$out/logs/golden.log" 2>&1; then failed=1; fi
grep "GOLDEN files" "$out/logs/golden.log" | tee -a "$out/results.txt" || echo "NO GOLDEN RESULT: $(tail -1 "$out/logs/golden.log")"
for entry in "${scenes[@]}"; do
  read -r mesh levels extra <<<"$entry"
  tag=$(echo "${extra:-}" | tr -c 'a-zA-Z0-9\n' '-' | sed 's/^-*//')
  scene="$mesh-s$levels${tag:+-$tag}"
  # mesh may name several models joined by '+': one side-by-side scene ("all together").
  inputs=()
  IFS='+' read -r -a models <<<"$mesh"
  # A model with an extension (a glTF that package_tools.sh made) is taken as it is.
  for m in "${models[@]}"; do [[ $m == *.* ]] && inputs+=("gpu-tools/data/$m") || inputs+=("gpu-tools/data/$m.off"); done
  [ "${#models[@]}" -gt 1 ] && scene="all${#models[@]}-s$levels${tag:+-$tag}"
  for mode in ${QBVH16_GPU_MODES:-paper watertight float}; do
    name="$scene-$mode"
    file="work-gpu/$name.qbvh16"
    # shellcheck disable=SC2086  # extra holds several words on purpose
    $q compile "${inputs[@]}" -o "$file" --mode "$mode" --subdivide "$levels" ${extra:-} --json -q >"$out/logs/$name.compile.json"
    $q validate "$file" -q
    for kind in camera diffuse shadow edges; do
      rays="work-gpu/$scene-$kind.npy"
      # Rays depend on the scene's geometry only through the paper-mode file, made first, so
      # both modes trace the same rays.
      if [ ! -f "$rays" ]; then
        case $kind in
          camera) $q rays "$file" --kind camera --width 1000 --height 1000 -o "$rays" -q ;;
          *) $q rays "$file" --kind "$kind" --count 1000000 --width 1000 --height 1000 -o "$rays" -q ;;
        esac
      fi
      any=(); [ "$kind" = shadow ] && any=(--any-hit)
      if ! $compare "$file" "$rays" "${any[@]}" --label "$name-$kind" >"$out/logs/$name-$kind.log" 2>&1; then failed=1; fi
      grep RESULT "$out/logs/$name-$kind.log" | tee -a "$out/results.txt" || echo "NO RESULT for $name-$kind: $(tail -1 "$out/logs/$name-$kind.log")"
    done
  done
done
# The loader's host-memory bound: armadillo at 3.3M triangles in float mode (191 MB; the
# default watertight file, 48 MB, is now under twice the allowance and would prove nothing),
# loaded by DeviceScene::load with 8 MiB of staging under an allowance of 24 MiB of host memory,
# which the CPU runtime's copying load must exceed (tests/gpu/gpu_load_bound.cu).
# QBVH16_GPU_BOUND=0 skips it.
if [ "${QBVH16_GPU_BOUND:-1}" != 0 ]; then
  big=work-gpu/bound-armadillo-s3-float.qbvh16
  $q compile gpu-tools/data/armadillo.off -o "$big" --subdivide 3 --mode float -q
  $q rays "$big" --kind diffuse --count 1000000 -o work-gpu/bound-rays.npy -q
  if ! build-gpu/tests/gpu/qbvh16_gpu_load_bound "$big" work-gpu/bound-rays.npy --staging $((8 << 20)) \
      >"$out/logs/bound.log" 2>&1; then failed=1; fi
  grep BOUND "$out/logs/bound.log" | tee -a "$out/results.txt" || echo "NO BOUND RESULT: $(tail -1 "$out/logs/bound.log")"
fi
# Instanced scenes (format 1.5): objects of every kind of file (watertight wide quads, clusters,
# float pairs, a framed paper file) placed QBVH16_GPU_INSTANCES times (default 1000) on a grid by
# bench/instances/instance_grid.py and linked; then QBVH16_GPU_MANY (default 10000) instances of
# bunny00 subdivided to 1.2M triangles (12 billion instanced triangles). Camera, diffuse and
# shadow rays, InstanceHit records compared byte for byte. QBVH16_GPU_INSTANCED=0 skips both.
if [ "${QBVH16_GPU_INSTANCED:-1}" != 0 ]; then
  objects=()
  i=0
  for spec in "armadillo 0" "bunny00 0 --leaves clusters" "fandisk_large 0 --mode float" \
              "refined_elephant 0 --mode paper --frame always"; do
    read -r mesh levels extra <<<"$spec"
    o="work-gpu/object$i.qbvh16"
    # shellcheck disable=SC2086
    $q compile "gpu-tools/data/$mesh.off" -o "$o" --subdivide "$levels" ${extra:-} -q
    objects+=("$o")
    i=$((i + 1))
  done
  $q compile gpu-tools/data/bunny00.off -o work-gpu/bunny-s2.qbvh16 --subdivide 2 -q
  for scene in "mixed ${QBVH16_GPU_INSTANCES:-1000} ${objects[*]}" "bunny-s2-x ${QBVH16_GPU_MANY:-10000} work-gpu/bunny-s2.qbvh16"; do
    read -r tag count members <<<"$scene"
    name="instanced-$tag$count"
    # shellcheck disable=SC2086
    python3 bench/instances/instance_grid.py $members --count "$count" -o "work-gpu/$name.json"
    t0=$(date +%s.%N)
    $q link "work-gpu/$name.json" -o "work-gpu/$name.qbvh16" -q
    echo "LINK $name $(python3 -c "print(round($(date +%s.%N) - $t0, 2))") s" | tee -a "$out/results.txt"
    $q validate "work-gpu/$name.qbvh16" -q
    $q info "work-gpu/$name.qbvh16" --json >"$out/logs/$name.info.json"
    for kind in camera diffuse shadow; do
      rays="work-gpu/$name-$kind.npy"
      case $kind in
        camera) $q rays "work-gpu/$name.qbvh16" --kind camera --width 1000 --height 1000 -o "$rays" -q ;;
        *) $q rays "work-gpu/$name.qbvh16" --kind "$kind" --count 1000000 --width 1000 --height 1000 -o "$rays" -q ;;
      esac
      any=(); [ "$kind" = shadow ] && any=(--any-hit)
      if ! $compare "work-gpu/$name.qbvh16" "$rays" "${any[@]}" --label "$name-$kind" >"$out/logs/$name-$kind.log" 2>&1; then failed=1; fi
      grep RESULT "$out/logs/$name-$kind.log" | tee -a "$out/results.txt" || echo "NO RESULT for $name-$kind: $(tail -1 "$out/logs/$name-$kind.log")"
    done
  done
fi
# The Python package's CUDA runtime (qbvh16.cuda) against its CPU runtime, where package_tools.sh
# carried a wheel: NumPy, CuPy, PyTorch and DLPack arrays in and out. QBVH16_GPU_PYTHON=0 skips it.
if [ "${QBVH16_GPU_PYTHON:-1}" != 0 ] && compgen -G "gpu-tools/python/qbvh16-*.whl" >/dev/null; then
  site=work-gpu/python-site
  rm -rf "$site"
  python3 -m pip install -q --no-index --no-deps --no-compile --target "$site" gpu-tools/python/qbvh16-*.whl
  # And its speed on the watertight scenes above, beside their RESULT lines' gpu_mrays.
  timing=()
  for f in work-gpu/*-watertight.qbvh16; do
    [ -f "$f" ] || continue
    scene=$(basename "$f" -watertight.qbvh16)
    for kind in camera diffuse shadow; do
      [ -f "work-gpu/$scene-$kind.npy" ] && timing+=(--time "$f" "work-gpu/$scene-$kind.npy" "$scene-watertight-$kind")
    done
  done
  if ! PYTHONPATH="$PWD/$site" python3 tests/gpu/python_cuda_check.py "$q" gpu-tools/data/bunny00.off \
      gpu-tools/data/armadillo.off --work work-gpu/python "${timing[@]}" >"$out/logs/python.log" 2>&1; then failed=1; fi
  grep "RESULT\|TIMING\|python_cuda_check" "$out/logs/python.log" | sed 's/^/PYTHON /' | tee -a "$out/results.txt" ||
    echo "NO PYTHON RESULT: $(tail -3 "$out/logs/python.log")"
fi
# Few files come back from a remote run: the summary (results.txt, gpu.txt) and one archive.
tar czf "$out/logs.tgz" -C "$out" logs && rm -rf "$out/logs"
[ "$failed" = 0 ] && echo "gpu checks: all hits identical" || echo "gpu checks: DIFFERENCES (see $out/logs.tgz)"
exit "$failed"
