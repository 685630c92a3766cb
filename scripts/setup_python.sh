#!/usr/bin/env bash
# The Python package's environment: a virtual environment in build/venv (Debian's python3, with
# its system packages visible) holding what the package builds with and is tested by, from PyPI:
# scikit-build-core, nanobind, NumPy, pytest, trimesh (the example) and Dask's distributed
# (qbvh16.distributed and its tests). Idempotent; scripts/setup.sh runs it.
# The benchmark peers (embreex, Open3D, trimesh) are bench/python/setup_peers.sh's.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=build/venv
if [ ! -x "$venv/bin/python" ]; then
  mkdir -p build
  /usr/bin/python3 -m venv --system-site-packages "$venv"
fi
# Pinned from below only: what pyproject.toml's build needs and the tests use.
"$venv/bin/python" -m pip install -q --disable-pip-version-check \
  "scikit-build-core>=0.10" "nanobind>=2.0" "numpy>=1.21" "pytest>=7" "trimesh>=4" "distributed>=2024.1"
echo "setup: Python environment $venv ready ($("$venv/bin/python" --version))"
