// quads.h - pairing triangles into quads (the paper's first step).
//
// Two triangles that share an edge and a material (or any two, for clustered leaves, whose
// materials are per triangle) become one quad; candidates are taken
// greedily, smallest quad perimeter first, so that quads stay compact and their leaves small;
// augmenting paths then pair most triangles the greedy order left alone (matching.h, on the
// graph of triangle_adjacency.h). Triangles still without a partner are stored alone.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "import/source_mesh.h"
#include "progress.h"
#include "triangle_adjacency.h"

namespace qbvh16::compiler {

// A quad (v0, v1, v2, v3), traced as triangles (v0, v1, v2) and (v0, v2, v3) with the shared
// edge as diagonal v0-v2, or a lone triangle (v0, v1, v2) with v3 == v2.
struct SourcePrimitive {
  std::array<uint32_t, 4> vertex;          // indices into SourceMesh::positions
  std::array<uint32_t, 2> source_triangle;  // [1] is kNoTriangle for a lone triangle
  uint32_t material;  // source_triangle[0]'s (the pairing may join two materials: across_materials)

  bool lone() const { return source_triangle[1] == kNoTriangle; }
};

struct QuadPairing {
  std::vector<SourcePrimitive> primitives;  // quads and lone triangles, in a fixed order
  uint64_t quads = 0;
  uint64_t lone_triangles = 0;
  // Lone by necessity: no neighbour that the rules of triangle_adjacency.h let it pair with
  // (a repeated corner, or every edge open, shared by three or more triangles, by one of the
  // other winding, or by another material).
  uint64_t unpairable_triangles = 0;
};

// Pairs the mesh's triangles on `threads` threads; the result is the same for every count.
// progress, if given, is advanced to its total (the triangles) pass by pass. across_materials:
// two triangles of different materials may pair (triangle_adjacency.h).
QuadPairing pair_triangles(const SourceMesh& mesh, unsigned threads = 1, Progress* progress = nullptr,
                           bool across_materials = false);

// One primitive per triangle, no pairing: the layout of float mode.
QuadPairing lone_triangles(const SourceMesh& mesh);

}  // namespace qbvh16::compiler
