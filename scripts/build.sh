#!/usr/bin/env bash
# Configures and builds qbvh16 in build/ (Release, Ninja). Run scripts/setup.sh first.
set -euo pipefail
cd "$(dirname "$0")/.."
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release ${QBVH16_CMAKE_ARGS:-} >/dev/null
cmake --build build -j "$(nproc)"
