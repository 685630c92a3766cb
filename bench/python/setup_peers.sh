#!/usr/bin/env bash
# The peers of bench/python/peers.py, from PyPI into the set-up's environment (build/venv,
# scripts/setup_python.sh): embreex (Embree 4), Open3D (its CPU build) and trimesh with rtree
# (its own ray_triangle needs it). Open3D's wheel needs libusb from Debian. Not part of the test
# set-up: only the benchmark uses them.
set -euo pipefail
cd "$(dirname "$0")/../.."
test -x build/venv/bin/python || { echo "setup_peers: run scripts/setup.sh first" >&2; exit 1; }
if ! dpkg-query -W -f='${Status}' libusb-1.0-0 2>/dev/null | grep -q "install ok installed"; then
  sudo_cmd=()
  [ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends libusb-1.0-0
fi
build/venv/bin/python -m pip install -q --disable-pip-version-check embreex open3d-cpu trimesh rtree
build/venv/bin/python -c "import embreex, open3d, trimesh, rtree; print('setup_peers: embreex, Open3D', open3d.__version__, 'and trimesh', trimesh.__version__, 'ready')"
