// clusters.h - clustered leaves (format 1.4): a watertight wide scene's leaves re-encoded so
// that each stores its distinct vertices once, at the fewest bits per axis, and its quads as
// four small indices (format.h, ClusterHeader).
//
// The lattice points do not change: each corner is the point the quad encoding gave it, so a
// clustered file decodes to the same vertices, bit for bit, and traces to the same hits as the
// scene it came from, while the vertex shared by six triangles is stored once per leaf, not
// about three times.
#pragma once

#include <cstdint>

#include "encoded_scene.h"

namespace qbvh16::compiler {

// What the clusters hold, for the statistics.
struct ClusterReport {
  uint64_t vertices = 0;     // distinct lattice points, summed over clusters
  uint64_t vertex_bits = 0;  // bits of the vertex streams (before word padding)
  uint64_t index_bits = 0;   // bits of the index streams (before word padding)
  uint64_t palettes = 0;     // clusters of several materials (each with a palette)
};

// Replaces the quads (QuadsQ16, LeafDecodeLattice and any precise leaves' high halves) of a
// watertight scene with wide nodes by clusters (ClusterHeaders, ClusterData), and the material
// of each quad, if the scene has several, by one material or a palette a cluster
// (ClusterMaterials). The same bytes for every thread count. Throws WriteError where a cluster
// exceeds the format's limits.
void encode_clusters(EncodedScene& scene, unsigned threads, ClusterReport* report = nullptr);

}  // namespace qbvh16::compiler
