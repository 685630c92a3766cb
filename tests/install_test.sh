#!/usr/bin/env bash
# Installs the build into a scratch prefix, then builds an outside project against it twice:
# with find_package(qbvh16) and with pkg-config. Both must load a compiled file and hit it.
#   install_test.sh BUILD_DIR SOURCE_DIR SCRATCH_DIR MESH
set -euo pipefail
build=$1 src=$2 scratch=$3 mesh=$4
rm -rf "$scratch" && mkdir -p "$scratch"
cmake --install "$build" --prefix "$scratch/prefix" >"$scratch/install.log"
"$scratch/prefix/bin/qbvh16" compile "$mesh" -o "$scratch/scene.qbvh16" -q
cmake -S "$src/tests/outside" -B "$scratch/outside" -DCMAKE_PREFIX_PATH="$scratch/prefix" >"$scratch/configure.log"
cmake --build "$scratch/outside" >"$scratch/build.log"
"$scratch/outside/outside" "$scratch/scene.qbvh16"
export PKG_CONFIG_PATH="$scratch/prefix/lib/pkgconfig"
c++ -o "$scratch/outside_pc" "$src/tests/outside/main.cpp" $(pkg-config --cflags --libs qbvh16)
"$scratch/outside_pc" "$scratch/scene.qbvh16"
echo "install_test: find_package and pkg-config consumers both work"
