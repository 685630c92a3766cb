#!/usr/bin/env bash
# Configures and builds qbvh16 in build/ (Release, Ninja). Run scripts/setup.sh first.
# Extra CMake arguments come from QBVH16_CMAKE_ARGS (e.g. -DQBVH16_CUDA=ON).
set -euo pipefail
cd "$(dirname "$0")/.."
# Debian's CUDA toolkit packages and NVIDIA's both may leave nvcc off PATH.
if ! command -v nvcc >/dev/null && [ -z "${CUDACXX:-}" ] && [ -x /usr/local/cuda/bin/nvcc ]; then
  export CUDACXX=/usr/local/cuda/bin/nvcc
fi
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release ${QBVH16_CMAKE_ARGS:-} >/dev/null
cmake --build build -j "$(nproc)"
# The Python package (pyproject.toml), installed into the set-up's environment: `pip install .`,
# its own build kept in build/python-wheel/ so that a second run rebuilds only what changed.
if [ -x build/venv/bin/python ]; then
  build/venv/bin/python -m pip install -q --disable-pip-version-check --no-build-isolation --no-deps .
fi
