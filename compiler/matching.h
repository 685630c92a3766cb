// matching.h - which triangles become quads: a matching on the graph of triangle_adjacency.h.
//
// First the greedy matching, smallest perimeter first (the paper's rule): it is the matching
// that taking candidate pairs in order of (perimeter, lower triangle, higher triangle) and
// keeping each whose triangles are both still free gives. Then augmenting paths pair most of
// the triangles greedy order left alone. Both run in parallel and give the same matching for
// every thread count (matching.cpp says how).
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "triangle_adjacency.h"

namespace qbvh16::compiler {

// partner[t]: the triangle t pairs with, or kNoTriangle.
std::vector<uint32_t> greedy_matching(const TriangleAdjacency& adjacency, unsigned threads);

// Re-pairs along augmenting paths: each adds one pair and keeps every paired triangle paired.
// done(share) after each batch of searches, share in [0, 1]: for a progress bar.
void augment_matching(const TriangleAdjacency& adjacency, std::vector<uint32_t>& partner, unsigned threads,
                      const std::function<void(double)>& done = {});

}  // namespace qbvh16::compiler
