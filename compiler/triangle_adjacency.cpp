// triangle_adjacency.cpp - each edge's uses gathered at its lower vertex, then matched there.
//
// Every use of an edge {a, b} (the triangle using it) is filed under min(a, b) with max(a, b)
// as its key: a counting pass, a prefix sum and a filling pass, all over the triangles in
// parallel. A vertex files few uses (about six on a closed mesh), so each triangle then finds
// its edges' other uses by scanning them; what it finds does not depend on the filing order,
// which the threads decide.
#include "triangle_adjacency.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <memory>

#include "parallel.h"

namespace qbvh16::compiler {
namespace {

bool degenerate(const std::array<uint32_t, 3>& v) { return v[0] == v[1] || v[1] == v[2] || v[2] == v[0]; }

// The slot k of triangle v whose edge (v[k], v[k + 1]) joins a and b in either direction.
int slot_of_edge(const std::array<uint32_t, 3>& v, uint32_t a, uint32_t b) {
  for (int k = 0; k < 3; ++k) {
    const uint32_t p = v[k], q = v[(k + 1) % 3];
    if ((p == a && q == b) || (p == b && q == a)) return k;
  }
  return -1;  // not reached: the use was filed from this edge
}

double distance(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  const double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}

}  // namespace

TriangleAdjacency triangle_adjacency(const SourceMesh& mesh, unsigned threads) {
  const uint64_t n = mesh.triangles.size();
  const size_t vertices = mesh.positions.size();
  TriangleAdjacency out;
  out.neighbour.assign(n, {kNoTriangle, kNoTriangle, kNoTriangle});
  out.perimeter.assign(n, {0.0, 0.0, 0.0});

  // Uses per lower vertex, then where each vertex's uses begin.
  std::unique_ptr<std::atomic<uint32_t>[]> cursor(new std::atomic<uint32_t>[vertices + 1]);
  for (size_t v = 0; v <= vertices; ++v) cursor[v].store(0, std::memory_order_relaxed);
  std::atomic<uint64_t> degenerate_count{0};
  parallel_ranges(n, threads, [&](uint64_t begin, uint64_t end) {
    uint64_t bad = 0;
    for (uint64_t t = begin; t < end; ++t) {
      const auto& v = mesh.triangles[t];
      if (degenerate(v)) {
        ++bad;
        continue;
      }
      for (int k = 0; k < 3; ++k) cursor[std::min(v[k], v[(k + 1) % 3])].fetch_add(1, std::memory_order_relaxed);
    }
    degenerate_count += bad;
  });
  out.degenerate = degenerate_count;
  std::vector<uint64_t> first(vertices + 1, 0);
  for (size_t v = 0; v < vertices; ++v) {
    first[v + 1] = first[v] + cursor[v].load(std::memory_order_relaxed);
    cursor[v].store(0, std::memory_order_relaxed);
  }

  // A use: the edge's upper vertex (the key) above the triangle.
  std::vector<uint64_t> uses(first[vertices]);
  parallel_ranges(n, threads, [&](uint64_t begin, uint64_t end) {
    for (uint64_t t = begin; t < end; ++t) {
      const auto& v = mesh.triangles[t];
      if (degenerate(v)) continue;
      for (int k = 0; k < 3; ++k) {
        const uint32_t a = v[k], b = v[(k + 1) % 3], low = std::min(a, b);
        uses[first[low] + cursor[low].fetch_add(1, std::memory_order_relaxed)] = uint64_t(std::max(a, b)) << 32 | t;
      }
    }
  });
  cursor.reset();

  // Each triangle's edges, looked up at their lower vertex: paired where that vertex files
  // exactly two uses of the edge. Each triangle writes its own slots; the perimeter is the
  // lower triangle's to compute, for both.
  parallel_ranges(n, threads, [&](uint64_t begin, uint64_t end) {
    for (uint64_t i = begin; i < end; ++i) {
      const uint32_t t = uint32_t(i);
      const auto& vt = mesh.triangles[t];
      if (degenerate(vt)) continue;
      for (int kt = 0; kt < 3; ++kt) {
        const uint32_t s0 = vt[kt], s1 = vt[(kt + 1) % 3], low = std::min(s0, s1), high = std::max(s0, s1);
        uint32_t u = kNoTriangle, uses_of_edge = 0;
        for (uint64_t e = first[low]; e < first[low + 1]; ++e) {
          if (uses[e] >> 32 != high) continue;
          ++uses_of_edge;
          if (uint32_t(uses[e]) != t) u = uint32_t(uses[e]);
        }
        // Two uses by two triangles, of one material; then opposite directions (t runs the
        // edge from s0 to s1, u from s1 to s0) and distinct corners off the edge.
        if (uses_of_edge != 2 || u == kNoTriangle || mesh.triangle_material[t] != mesh.triangle_material[u]) continue;
        const auto& vu = mesh.triangles[u];
        const int ku = slot_of_edge(vu, s0, s1);
        const uint32_t o0 = vt[(kt + 2) % 3], o1 = vu[(ku + 2) % 3];
        if (vu[ku] != s1 || o0 == o1) continue;
        out.neighbour[t][kt] = u;
        if (t < u) {
          const auto& p = mesh.positions;
          // The quad's outline, in one order for the pair (from the lower triangle's side).
          const double perimeter = distance(p[s0], p[o0]) + distance(p[o0], p[s1]) + distance(p[s1], p[o1]) +
                                   distance(p[o1], p[s0]);
          out.perimeter[t][kt] = perimeter;
          out.perimeter[u][ku] = perimeter;
        }
      }
    }
  });
  return out;
}

}  // namespace qbvh16::compiler
