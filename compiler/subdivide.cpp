// subdivide.cpp - one pass per level over the triangles; each edge's midpoint is numbered in
// order of the edge's first use (triangle by triangle, edges (a, b), (b, c), (c, a)), so the
// output depends only on the input. In parallel: the uses of each edge are filed at its lower
// vertex (edge_uses.h), each use finds the first use of its edge there, and a prefix count
// over the first uses, in use order, numbers the midpoints as a sequential pass would.
#include "subdivide.h"

#include <stdexcept>

#include "edge_uses.h"
#include "parallel.h"

namespace qbvh16::compiler {
namespace {

void subdivide_once(SourceMesh& mesh, unsigned threads) {
  const uint64_t triangles = mesh.triangles.size();
  if (4 * triangles > 0xFFFFFFFFull || mesh.positions.size() + 3 * triangles > 0xFFFFFFFFull)
    throw std::invalid_argument("subdivision would exceed 2^32 triangles or vertices");
  // Use u = 3t + k is edge k of triangle t (k = 0: a-b, 1: b-c, 2: c-a); below 2^32 by the
  // check above.
  const EdgeUses uses = file_edge_uses(
      mesh, threads, [](uint64_t) { return false; }, [](uint64_t t, int k) { return uint32_t(3 * t + uint64_t(k)); });
  const uint64_t use_count = 3 * triangles;
  std::vector<uint32_t> first_use(use_count);
  parallel_for(triangles, threads, [&](uint64_t t) {
    const auto& v = mesh.triangles[t];
    for (int k = 0; k < 3; ++k) {
      uint32_t least = uint32_t(3 * t + uint64_t(k));
      uses.for_each_use(v[k], v[(k + 1) % 3], [&](uint32_t u) { least = std::min(least, u); });
      first_use[3 * t + uint64_t(k)] = least;
    }
  });

  // Midpoint numbers: the old vertices, then one per first use, in use order. Each range
  // counts its first uses, then numbers them from where the ranges before it end.
  const uint64_t old_vertices = mesh.positions.size();
  const uint64_t ranges = std::max<uint64_t>(1, std::min<uint64_t>(threads, use_count / 4096));
  auto range_begin = [&](uint64_t r) { return use_count * r / ranges; };
  std::vector<uint64_t> numbered_before(ranges + 1, 0);
  parallel_for(ranges, threads, [&](uint64_t r) {
    uint64_t count = 0;
    for (uint64_t u = range_begin(r); u < range_begin(r + 1); ++u) count += first_use[u] == u;
    numbered_before[r + 1] = count;
  });
  for (uint64_t r = 0; r < ranges; ++r) numbered_before[r + 1] += numbered_before[r];
  std::vector<uint32_t> midpoint(use_count);
  mesh.positions.resize(old_vertices + numbered_before[ranges]);
  parallel_for(ranges, threads, [&](uint64_t r) {
    uint64_t next = old_vertices + numbered_before[r];
    for (uint64_t u = range_begin(r); u < range_begin(r + 1); ++u) {
      if (first_use[u] != u) continue;
      const auto& v = mesh.triangles[u / 3];
      const auto& p = mesh.positions[v[u % 3]];
      const auto& q = mesh.positions[v[(u % 3 + 1) % 3]];
      mesh.positions[next] = {0.5 * p[0] + 0.5 * q[0], 0.5 * p[1] + 0.5 * q[1], 0.5 * p[2] + 0.5 * q[2]};
      midpoint[u] = uint32_t(next++);
    }
  });

  std::vector<std::array<uint32_t, 3>> out(4 * triangles);
  std::vector<uint32_t> material(4 * triangles);
  parallel_for(triangles, threads, [&](uint64_t t) {
    const auto [a, b, c] = mesh.triangles[t];
    // A later use takes its first use's number (numbered above, by another range perhaps).
    const uint32_t ab = midpoint[first_use[3 * t]], bc = midpoint[first_use[3 * t + 1]],
                   ca = midpoint[first_use[3 * t + 2]];
    out[4 * t] = {a, ab, ca};
    out[4 * t + 1] = {ab, b, bc};
    out[4 * t + 2] = {ca, bc, c};
    out[4 * t + 3] = {ab, bc, ca};
    for (int k = 0; k < 4; ++k) material[4 * t + uint64_t(k)] = mesh.triangle_material[t];
  });
  mesh.triangles = std::move(out);
  mesh.triangle_material = std::move(material);
}

}  // namespace

void subdivide(SourceMesh& mesh, unsigned levels, unsigned threads) {
  for (unsigned i = 0; i < levels; ++i) subdivide_once(mesh, threads);
}

}  // namespace qbvh16::compiler
