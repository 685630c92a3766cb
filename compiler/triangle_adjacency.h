// triangle_adjacency.h - which triangles may pair into a quad, across which edge, and the
// quad's perimeter: the graph the quad pairing matches on (quads.h).
//
// Triangles t and u may pair across an edge when
// - both have three distinct corners;
// - the edge is used by exactly these two triangles, once in each direction (so the quad keeps
//   both windings: the rule the half-edge structure used here before enforced, without its
//   demand that every vertex be manifold, which pairing does not need);
// - their corners off the edge differ (else the two are one triangle seen from both sides);
// - they have the same material, unless materials are per triangle (clustered leaves, whose
//   palettes name a material for each triangle of a quad: across_materials).
// Such a pair shares exactly one edge. Built in parallel; the result does not depend on the
// thread count (each edge's two uses are found by sorting, not by arrival order).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "import/source_mesh.h"

namespace qbvh16::compiler {

constexpr uint32_t kNoTriangle = 0xFFFFFFFFu;

struct TriangleAdjacency {
  // neighbour[t][k]: the triangle that t may pair with across its edge k (corners k, k + 1),
  // or kNoTriangle.
  std::vector<std::array<uint32_t, 3>> neighbour;
  // perimeter[t][k]: the outline of that quad (its four edges other than the shared one),
  // computed once per pair so that both triangles hold the same value.
  std::vector<std::array<double, 3>> perimeter;

  // Whether triangle t has any neighbour it may pair with.
  bool has_candidate(uint32_t t) const {
    const auto& k = neighbour[t];
    return k[0] != kNoTriangle || k[1] != kNoTriangle || k[2] != kNoTriangle;
  }
};

TriangleAdjacency triangle_adjacency(const SourceMesh& mesh, unsigned threads, bool across_materials = false);

}  // namespace qbvh16::compiler
