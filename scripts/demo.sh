#!/usr/bin/env bash
# The main job on the built-in default scene: set up, build, compile CGAL's Stanford bunny
# (bunny00.off, 75k triangles) to .qbvh16 (watertight mode, the default), validate it against
# the source mesh (integrity, conservative boxes, gaps and leaks), render it, print the stats.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
mkdir -p build/demo
scene=build/cgal-data/data/meshes/bunny00.off
build/cli/qbvh16 compile "$scene" -o build/demo/bunny.qbvh16
build/cli/qbvh16 validate build/demo/bunny.qbvh16 --source "$scene"
build/cli/qbvh16 render build/demo/bunny.qbvh16 -o build/demo/bunny.png
echo "demo: wrote build/demo/bunny.qbvh16 and build/demo/bunny.png"
