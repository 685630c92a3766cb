#!/usr/bin/env bash
# Installs every build and test dependency from Debian's packages. Idempotent: a second run
# installs nothing. Run as root (or with sudo available).
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config python3 python3-numpy python3-venv
  libopenmesh-dev libcgal-dev libgmp-dev libmpfr-dev libboost-dev
  libdraco-dev draco libtinygltf-dev libstb-dev nlohmann-json3-dev
  libopenexr-dev libimath-dev libcli11-dev
  libgtest-dev libgmock-dev
  clang libclang-rt-14-dev   # libFuzzer and the sanitizers (fuzz/)
  libcgal-demo   # CGAL's mesh data set: /usr/share/doc/libcgal-dev/data.tar.gz
  libembree-dev python3-matplotlib   # the benchmark peer (Embree 3) and the plots of bench/
  libmeshoptimizer-dev   # bench/meshlet_compare.cpp: our clusters against its meshlets
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  sudo_cmd=()
  [ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
  "${sudo_cmd[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
test -f /usr/share/doc/libcgal-dev/data.tar.gz || { echo "setup: CGAL data set missing after install" >&2; exit 1; }
echo "setup: all dependencies present"
"$(dirname "$0")/setup_python.sh"   # build/venv: the Python package's build and test tools (PyPI)
