// edge_uses.h - every use of an edge by a triangle, filed under the edge's lower vertex: the
// connectivity that quad pairing (triangle_adjacency.cpp) and subdivision (subdivide.cpp)
// read, built in parallel without a hash table.
//
// A counting pass, a prefix sum and a filling pass over the triangles. The filling order
// within a vertex depends on the threads, so readers must not depend on it (they look for
// the uses of an edge, or the least of them). A vertex files few uses (about six on a closed
// mesh), so finding an edge's uses is a short scan.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <memory>
#include <vector>

#include "import/source_mesh.h"
#include "parallel.h"

namespace qbvh16::compiler {

struct EdgeUses {
  // The uses of edges whose lower vertex is v: entries [first[v], first[v + 1]) of `use`, each
  // the edge's upper vertex << 32 | the tag its filer gave it.
  std::vector<uint64_t> first;
  std::vector<uint64_t> use;

  // f(tag) for each use of edge {a, b}.
  template <class F>
  void for_each_use(uint32_t a, uint32_t b, const F& f) const {
    const uint32_t low = std::min(a, b), high = std::max(a, b);
    for (uint64_t e = first[low]; e < first[low + 1]; ++e)
      if (use[e] >> 32 == high) f(uint32_t(use[e]));
  }
};

// Edge k of triangle t runs from corner k to corner k + 1 (mod 3). Files the edges of every
// triangle t for which skip(t) is false, each use with tag(t, k).
template <class Skip, class Tag>
EdgeUses file_edge_uses(const SourceMesh& mesh, unsigned threads, const Skip& skip, const Tag& tag) {
  const uint64_t n = mesh.triangles.size();
  const size_t vertices = mesh.positions.size();
  std::unique_ptr<std::atomic<uint32_t>[]> cursor(new std::atomic<uint32_t>[vertices + 1]);
  for (size_t v = 0; v <= vertices; ++v) cursor[v].store(0, std::memory_order_relaxed);
  parallel_ranges(n, threads, [&](uint64_t begin, uint64_t end) {
    for (uint64_t t = begin; t < end; ++t) {
      if (skip(t)) continue;
      const auto& v = mesh.triangles[t];
      for (int k = 0; k < 3; ++k) cursor[std::min(v[k], v[(k + 1) % 3])].fetch_add(1, std::memory_order_relaxed);
    }
  });
  EdgeUses out;
  out.first.assign(vertices + 1, 0);
  for (size_t v = 0; v < vertices; ++v) {
    out.first[v + 1] = out.first[v] + cursor[v].load(std::memory_order_relaxed);
    cursor[v].store(0, std::memory_order_relaxed);
  }
  out.use.resize(out.first[vertices]);
  parallel_ranges(n, threads, [&](uint64_t begin, uint64_t end) {
    for (uint64_t t = begin; t < end; ++t) {
      if (skip(t)) continue;
      const auto& v = mesh.triangles[t];
      for (int k = 0; k < 3; ++k) {
        const uint32_t a = v[k], b = v[(k + 1) % 3], low = std::min(a, b);
        const uint64_t at = out.first[low] + cursor[low].fetch_add(1, std::memory_order_relaxed);
        out.use[at] = uint64_t(std::max(a, b)) << 32 | tag(t, k);
      }
    }
  });
  return out;
}

}  // namespace qbvh16::compiler
