// triangle_adjacency.cpp - each triangle's edges looked up among the uses filed at their lower
// vertex (edge_uses.h); what a triangle finds does not depend on the filing order.
#include "triangle_adjacency.h"

#include <algorithm>
#include <cmath>

#include "edge_uses.h"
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

// Triangle t and triangle u across t's edge kt: the edge's corners as t runs it (s0 to s1), the
// corners off it (o0 of t, o1 of u), and the edge's slot in u.
struct EdgePair {
  uint32_t s0, s1, o0, o1;
  int ku;
};
EdgePair edge_pair(const SourceMesh& mesh, uint32_t t, int kt, uint32_t u) {
  const auto& vt = mesh.triangles[t];
  const auto& vu = mesh.triangles[u];
  EdgePair e;
  e.s0 = vt[kt];
  e.s1 = vt[(kt + 1) % 3];
  e.ku = slot_of_edge(vu, e.s0, e.s1);
  e.o0 = vt[(kt + 2) % 3];
  e.o1 = vu[(e.ku + 2) % 3];
  return e;
}

double distance(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  const double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}

}  // namespace

TriangleAdjacency triangle_adjacency(const SourceMesh& mesh, unsigned threads, bool across_materials) {
  const uint64_t n = mesh.triangles.size();
  TriangleAdjacency out;
  out.neighbour.assign(n, {kNoTriangle, kNoTriangle, kNoTriangle});

  // The edge table is freed before the perimeters are allocated: the two together were the
  // pairing's peak of memory.
  {
    const EdgeUses uses = file_edge_uses(
        mesh, threads, [&](uint64_t t) { return degenerate(mesh.triangles[t]); },
        [](uint64_t t, int) { return uint32_t(t); });

    // Each triangle's edges, looked up at their lower vertex: paired where that vertex files
    // exactly two uses of the edge. Each triangle writes its own slots.
    parallel_ranges(n, threads, [&](uint64_t begin, uint64_t end) {
      for (uint64_t i = begin; i < end; ++i) {
        const uint32_t t = uint32_t(i);
        const auto& vt = mesh.triangles[t];
        if (degenerate(vt)) continue;
        for (int kt = 0; kt < 3; ++kt) {
          const uint32_t s0 = vt[kt], s1 = vt[(kt + 1) % 3];
          uint32_t u = kNoTriangle, uses_of_edge = 0;
          uses.for_each_use(s0, s1, [&](uint32_t other) {
            ++uses_of_edge;
            if (other != t) u = other;
          });
          // Two uses by two triangles, of one material (unless across_materials); then opposite
          // directions (t runs the edge from s0 to s1, u from s1 to s0) and distinct corners off
          // the edge.
          if (uses_of_edge != 2 || u == kNoTriangle) continue;
          if (!across_materials && mesh.triangle_material[t] != mesh.triangle_material[u]) continue;
          const EdgePair e = edge_pair(mesh, t, kt, u);
          if (mesh.triangles[u][e.ku] != s1 || e.o0 == e.o1) continue;
          out.neighbour[t][kt] = u;
        }
      }
    });
  }

  // Each pair's perimeter, the lower triangle's to compute for both.
  out.perimeter.assign(n, {0.0, 0.0, 0.0});
  parallel_ranges(n, threads, [&](uint64_t begin, uint64_t end) {
    for (uint64_t i = begin; i < end; ++i) {
      const uint32_t t = uint32_t(i);
      for (int kt = 0; kt < 3; ++kt) {
        const uint32_t u = out.neighbour[t][kt];
        if (u == kNoTriangle || u < t) continue;
        const EdgePair e = edge_pair(mesh, t, kt, u);
        const auto& p = mesh.positions;
        // The quad's outline, in one order for the pair (from the lower triangle's side).
        const double perimeter = distance(p[e.s0], p[e.o0]) + distance(p[e.o0], p[e.s1]) +
                                 distance(p[e.s1], p[e.o1]) + distance(p[e.o1], p[e.s0]);
        out.perimeter[t][kt] = perimeter;
        out.perimeter[u][e.ku] = perimeter;
      }
    }
  });
  return out;
}

}  // namespace qbvh16::compiler
