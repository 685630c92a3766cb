#!/bin/sh
# Regenerates the test vectors of spec/vectors/ (see README.md). Run from the repository root:
#   sh spec/vectors/regenerate.sh [path/to/qbvh16]
set -e
Q=$(realpath "${1:-build/cli/qbvh16}")
V=spec/vectors
compile() {  # NAME SOURCE OPTIONS...
  name=$1; src=$2; shift 2
  "$Q" -q compile "$V/src/$src" -o "$V/$name.qbvh16" "$@"
}
for m in tetra:tetra.obj grid2x2:grid2x2.obj strip:strip.off lone:lone.obj; do
  n=${m%%:*}; s=${m#*:}
  compile "$n.paper" "$s" --mode paper --leaf-size 1
  compile "$n.watertight" "$s" --mode watertight --nodes pairs --leaf-size 2
  compile "$n.float" "$s" --mode float --leaf-size 2
  compile "$n.precise" "$s" --mode watertight --nodes pairs --leaf-size 1 --max-error-relative 1e-6
  compile "$n.wide-nodes" "$s" --mode watertight --nodes wide --leaf-size 1
done
compile strip.paper-ids strip.off --mode paper --leaf-size 2 --keep-ids
compile strip.watertight-ids strip.off --mode watertight --nodes pairs --keep-ids
compile strip.float-ids strip.off --mode float --leaf-size 1 --keep-ids
compile tetra.framed tetra.obj --mode watertight --nodes pairs --leaf-size 1 --frame always
compile grid2x2.paper-framed grid2x2.obj --mode paper --leaf-size 1 --frame always
compile strip.float-framed strip.off --mode float --leaf-size 1 --frame always
compile tetra.wide-nodes-framed tetra.obj --mode watertight --nodes wide --leaf-size 1 --frame always
compile grid2x2.wide-nodes-w2 grid2x2.obj --mode watertight --nodes wide --leaf-size 1 --node-width 2
compile strip.wide-nodes-w2 strip.off --mode watertight --nodes wide --leaf-size 1 --node-width 2
# Clustered leaves (format 1.4): the wide-node vectors above with --leaves clusters, and one
# under an error budget (the widest fields). One line each: python/test_qbvh16_reader.py reads
# these lines to compile each one's quad-leaf twin (the same options without --leaves clusters).
compile tetra.clusters tetra.obj --mode watertight --nodes wide --leaves clusters --leaf-size 1
compile grid2x2.clusters grid2x2.obj --mode watertight --nodes wide --leaves clusters --leaf-size 1
compile strip.clusters strip.off --mode watertight --nodes wide --leaves clusters --leaf-size 1
compile lone.clusters lone.obj --mode watertight --nodes wide --leaves clusters --leaf-size 1
compile tetra.clusters-framed tetra.obj --mode watertight --nodes wide --leaves clusters --leaf-size 1 --frame always
compile grid2x2.clusters-w2 grid2x2.obj --mode watertight --nodes wide --leaves clusters --leaf-size 1 --node-width 2
compile strip.clusters-w2 strip.off --mode watertight --nodes wide --leaves clusters --leaf-size 1 --node-width 2
compile strip.clusters-budget strip.off --mode watertight --nodes wide --leaves clusters --leaf-size 1 --max-error-relative 1e-7
compile grid2x2-materials.clusters grid2x2-materials.obj --mode watertight --nodes wide --leaves clusters --leaf-size 1
compile grid2x2-materials.wide-nodes grid2x2-materials.obj --mode watertight --nodes wide --leaf-size 1  # its quad-leaf twin: MaterialIds
# An instanced scene (format 1.5): vectors above placed as instances (src/scene.instances.json).
"$Q" -q link "$V/src/scene.instances.json" -o "$V/scene.instances.qbvh16"
# Expected values: the C++ side's description of each file, and its hits for rays that the
# Python reader aims at the centroid of every decoded triangle.
for f in "$V"/*.qbvh16; do
  b=$(basename "$f" .qbvh16)
  (cd "$V" && "$Q" info "$b.qbvh16" --json > "$b.expected.json")
  /usr/bin/python3 python/test_qbvh16_reader.py --make-rays "$f" "$V/$b.rays.npy"
  "$Q" -q trace "$f" --rays "$V/$b.rays.npy" --out "$V/$b.hits.npy"
done
