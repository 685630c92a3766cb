#!/usr/bin/env bash
# On the CPU machine: puts the qbvh16 program (built with CUDA), the shared libraries it needs
# from Debian's packages, and the CGAL meshes of the GPU checks into gpu-tools/ (git-ignored),
# to be carried to the GPU machine, which has CUDA but none of those packages and no registry.
set -euo pipefail
cd "$(dirname "$0")/../.."
QBVH16_CMAKE_ARGS="-DQBVH16_CUDA=ON" scripts/build.sh
rm -rf gpu-tools && mkdir -p gpu-tools/bin gpu-tools/lib gpu-tools/data
cp build/cli/qbvh16 gpu-tools/bin/
# Every library the program loads, except the C library and the compiler's own runtime, which
# the GPU machine has in newer versions.
ldd build/cli/qbvh16 | awk '/=> \// {print $3}' | while read -r lib; do
  case "$(basename "$lib")" in
    libc.so*|libm.so*|libpthread.so*|libdl.so*|librt.so*|ld-linux*|libstdc++.so*|libgcc_s.so*) ;;
    *) cp -L "$lib" gpu-tools/lib/ ;;
  esac
done
for m in armadillo bunny00 refined_elephant fandisk_large ChineseDragon-10kv; do cp "build/cgal-data/data/meshes/$m.off" gpu-tools/data/; done
# A multi-material glTF for the GPU's material reads (hit_material through ClusterMaterials):
# blobby-shuffled cut into faces, nearly every cluster a palette; 24 materials, so a palette's
# materials are 5 bits wide and some straddle two words.
/usr/bin/python3 bench/multi_material_gltf.py build/cgal-data/data/meshes/blobby-shuffled.off \
  gpu-tools/data/blobby-shuffled-m24.gltf --materials 24
# The Python package built with the CUDA runtime, for the GPU machine's Python (3.12; its ABI
# must match): a wheel that run_gpu_checks.sh installs there (its Debian libraries are those of
# the program, in gpu-tools/lib). QBVH16_GPU_PYTHON names a Python 3.12 with nanobind and
# scikit-build-core (default: one made here in build/venv-gpu from pyenv's or the PATH's 3.12).
gpu_python=${QBVH16_GPU_PYTHON:-}
if [ -z "$gpu_python" ]; then
  base=
  for candidate in python3.12 /root/.pyenv/versions/3.12*/bin/python3.12; do
    if "$candidate" -c 'import sys; assert sys.version_info[:2] == (3, 12)' 2>/dev/null; then base=$candidate; break; fi
  done
  if [ -n "$base" ]; then
    [ -x build/venv-gpu/bin/python ] || "$base" -m venv build/venv-gpu
    build/venv-gpu/bin/python -m pip install -q --disable-pip-version-check "scikit-build-core>=0.10" "nanobind>=2.0"
    gpu_python=build/venv-gpu/bin/python
  fi
fi
if [ -n "$gpu_python" ]; then
  mkdir -p gpu-tools/python
  "$gpu_python" -m pip wheel -q --disable-pip-version-check --no-build-isolation --no-deps . \
    -C cmake.define.QBVH16_CUDA=ON -C cmake.define.CMAKE_CUDA_ARCHITECTURES=90 -w gpu-tools/python
else
  echo "package_tools: no Python 3.12 here: the GPU check of the Python package is left out" >&2
fi
# Dask's distributed and its dependencies as wheels for that Python (3.12), for qbvh16.distributed
# there (bench/distributed/gpu_billion.sh): the GPU machine reaches no package index.
mkdir -p gpu-tools/wheels
build/venv/bin/python -m pip download -q --disable-pip-version-check --only-binary=:all: --python-version 3.12 \
  --implementation cp --abi cp312 --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 \
  --platform manylinux_2_28_x86_64 --platform linux_x86_64 "distributed>=2024.1" -d gpu-tools/wheels
du -sh gpu-tools
