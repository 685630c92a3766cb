// quads.cpp - the pairs of the matching written out as quads, lone triangles between them.
#include "quads.h"

#include "matching.h"
#include "parallel.h"

namespace qbvh16::compiler {
namespace {

SourcePrimitive lone(const SourceMesh& mesh, uint32_t t) {
  const auto& v = mesh.triangles[t];
  return SourcePrimitive{{v[0], v[1], v[2], v[2]}, {t, kNoTriangle}, mesh.triangle_material[t]};
}

// The quad of t0 and t1, paired across edge k of t0. Triangle t0 is (s0, s1, o0) and t1
// (s1, s0, o1) (triangle_adjacency.h: opposite directions); the quad (s1, o0, s0, o1) gives
// back both with their winding: (v0, v1, v2) = t0 and (v0, v2, v3) = t1.
SourcePrimitive quad(const SourceMesh& mesh, uint32_t t0, int k, uint32_t t1) {
  const auto& a = mesh.triangles[t0];
  const auto& b = mesh.triangles[t1];
  const uint32_t s0 = a[k], s1 = a[(k + 1) % 3], o0 = a[(k + 2) % 3];
  uint32_t o1 = b[0];
  for (const uint32_t c : b)
    if (c != s0 && c != s1) o1 = c;
  return SourcePrimitive{{s1, o0, s0, o1}, {t0, t1}, mesh.triangle_material[t0]};
}

}  // namespace

QuadPairing lone_triangles(const SourceMesh& mesh) {
  QuadPairing out;
  out.primitives.reserve(mesh.triangles.size());
  for (uint32_t t = 0; t < mesh.triangles.size(); ++t) out.primitives.push_back(lone(mesh, t));
  out.lone_triangles = mesh.triangles.size();
  return out;
}

QuadPairing pair_triangles(const SourceMesh& mesh, unsigned threads, Progress* progress, bool across_materials) {
  const uint32_t n = uint32_t(mesh.triangles.size());
  // The passes' shares of the stage, as measured at 13.3M triangles on 2 threads.
  auto reached = [&](double share) {
    if (progress) progress->reach(share);
  };
  TriangleAdjacency adjacency = triangle_adjacency(mesh, threads, across_materials);
  reached(0.4);
  std::vector<uint32_t> partner = greedy_matching(adjacency, threads);
  reached(0.5);
  augment_matching(adjacency, partner, threads, [&](double share) { reached(0.5 + 0.45 * share); });
  // Matched: the perimeters, the largest array, are freed before the primitives come (a swap:
  // assigning {} would keep the capacity).
  std::vector<std::array<double, 3>>().swap(adjacency.perimeter);

  // One primitive per lone triangle and per pair (at its lower triangle), in triangle order:
  // each range counts its own, then writes them where the counts before it end.
  auto leads = [&](uint32_t t) { return partner[t] == kNoTriangle || t < partner[t]; };
  const uint64_t ranges = std::max<uint64_t>(1, std::min<uint64_t>(threads, n / 1024));
  std::vector<uint64_t> start(ranges + 1, 0);
  parallel_for(ranges, threads, [&](uint64_t r) {
    for (uint64_t t = n * r / ranges; t < n * (r + 1) / ranges; ++t) start[r + 1] += leads(uint32_t(t));
  });
  for (uint64_t r = 0; r < ranges; ++r) start[r + 1] += start[r];
  QuadPairing out;
  out.primitives.resize(start[ranges]);
  std::vector<uint64_t> quads(ranges, 0), unpairable(ranges, 0);
  parallel_for(ranges, threads, [&](uint64_t r) {
    SourcePrimitive* p = out.primitives.data() + start[r];
    for (uint64_t i = n * r / ranges; i < n * (r + 1) / ranges; ++i) {
      const uint32_t t = uint32_t(i), u = partner[t];
      if (!leads(t)) continue;
      if (u == kNoTriangle) {
        *p++ = lone(mesh, t);
        unpairable[r] += !adjacency.has_candidate(t);
        continue;
      }
      int k = 0;
      while (adjacency.neighbour[t][k] != u) ++k;
      *p++ = quad(mesh, t, k, u);
      ++quads[r];
    }
  });
  for (uint64_t r = 0; r < ranges; ++r) {
    out.quads += quads[r];
    out.unpairable_triangles += unpairable[r];
  }
  out.lone_triangles = out.primitives.size() - out.quads;
  reached(1.0);
  return out;
}

}  // namespace qbvh16::compiler
