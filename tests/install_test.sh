#!/usr/bin/env bash
# Installs the build into a scratch prefix, then builds an outside project against it twice:
# with find_package(qbvh16) and with pkg-config. Both must load a compiled file and hit it.
# Both are built the way an app tuned for speed would be, -O3 -march=native -ffp-contract=fast,
# and trace rays through the header-only traversal compiled with those flags: their hits must
# equal the qbvh16 program's to the bit, which holds only because the numerical flags travel
# with the package (qbvh16::format's options, qbvh16.pc's Cflags).
#   install_test.sh BUILD_DIR SOURCE_DIR SCRATCH_DIR MESH
set -euo pipefail
build=$1 src=$2 scratch=$3 mesh=$4
rm -rf "$scratch" && mkdir -p "$scratch"
cmake --install "$build" --prefix "$scratch/prefix" >"$scratch/install.log"
qbvh16="$scratch/prefix/bin/qbvh16"
# The C API's shared library, by its SONAME.
test -e "$scratch/prefix/lib/libqbvh16.so.1" || { echo "install_test: libqbvh16.so.1 not installed" >&2; exit 1; }
app_flags="-O3 -march=native -ffp-contract=fast"

cmake -S "$src/tests/outside" -B "$scratch/outside" -DCMAKE_PREFIX_PATH="$scratch/prefix" \
  -DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_FLAGS="$app_flags" >"$scratch/configure.log"
cmake --build "$scratch/outside" >"$scratch/build.log"
export PKG_CONFIG_PATH="$scratch/prefix/lib/pkgconfig"
# shellcheck disable=SC2046,SC2086
c++ $app_flags -o "$scratch/outside_pc" "$src/tests/outside/main.cpp" $(pkg-config --cflags --libs qbvh16)

# The payload of a .npy file starts after its 10-byte preamble and its header.
npy_data_offset() { echo $((10 + $(od -An -tu2 -j8 -N2 "$1"))); }

for mode in watertight paper float; do
  scene="$scratch/scene-$mode.qbvh16"
  "$qbvh16" compile "$mesh" -o "$scene" --mode "$mode" -q
  "$scratch/outside/outside" "$scene"
  "$scratch/outside_pc" "$scene"
  "$qbvh16" rays "$scene" -o "$scratch/rays.npy" --kind diffuse --count 100000 -q
  "$qbvh16" trace "$scene" --rays "$scratch/rays.npy" --out "$scratch/reference.npy" -q
  for app in outside/outside outside_pc; do
    "$scratch/$app" "$scene" "$scratch/rays.npy" "$scratch/hits.bin" >/dev/null
    if ! cmp -s -i "$(npy_data_offset "$scratch/reference.npy"):0" "$scratch/reference.npy" "$scratch/hits.bin"; then
      echo "install_test: $mode: $app ($app_flags) does not reproduce the program's hits bit for bit" >&2
      exit 1
    fi
  done
done
echo "install_test: find_package and pkg-config consumers both work, and reproduce the hits bit for bit"
