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

# The installed headers are the API (README, "Public headers") and what it includes: every header
# outside qbvh16/detail/ must be an API header, every detail header must be reached from one
# (else it is private and must not be installed), and each API header compiles on its own.
python3 - "$scratch/prefix/include" <<'PY'
import os, re, sys
root = sys.argv[1]
api = {"qbvh16.h", "qbvh16/scene.h", "qbvh16/ray.h", "qbvh16/cuda/device_scene.h", "qbvh16/cuda/device_trace.cuh"}
installed = {os.path.relpath(os.path.join(d, f), root) for d, _, fs in os.walk(root) for f in fs}
problems = [f"{h}: installed but neither API nor under qbvh16/detail/"
            for h in sorted(installed) if h not in api and not h.startswith("qbvh16/detail/")]
problems += [f"{h}: API header not installed" for h in sorted(api - installed) if "cuda" not in h]
reached, todo = set(), [h for h in api if h in installed]
while todo:
    h = todo.pop()
    if h in reached:
        continue
    reached.add(h)
    for name in re.findall(r'#\s*include\s*"([^"]+)"', open(os.path.join(root, h)).read()):
        if name not in installed:
            problems.append(f"{h} includes \"{name}\", which is not installed")
        else:
            todo.append(name)
problems += [f"{h}: installed, but no API header includes it" for h in sorted(installed - reached)]
if problems:
    sys.exit("install_test: the installed headers break the rule:\n  " + "\n  ".join(problems))
PY
for h in qbvh16.h qbvh16/scene.h qbvh16/ray.h; do
  compiler=(c++ -x c++ -std=c++17)
  [ "$h" = qbvh16.h ] && compiler=(cc -x c)
  echo "#include \"$h\"" | "${compiler[@]}" -fsyntax-only -I"$scratch/prefix/include" - ||
    { echo "install_test: $h does not compile on its own" >&2; exit 1; }
done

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
