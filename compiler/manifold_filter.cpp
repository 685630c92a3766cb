// manifold_filter.cpp - edge rules in one pass, then vertex fans until nothing changes
// (dropping a face can split a fan in two, so one pass is not enough).
#include "manifold_filter.h"

#include <algorithm>
#include <numeric>
#include <unordered_map>

namespace qbvh16::compiler {
namespace {

uint64_t edge_key(uint32_t a, uint32_t b) { return uint64_t(a) << 32 | b; }

// Union-find over the faces around one vertex.
uint32_t find(std::vector<uint32_t>& parent, uint32_t x) {
  while (parent[x] != x) x = parent[x] = parent[parent[x]];
  return x;
}

}  // namespace

std::vector<uint8_t> manifold_triangles(const SourceMesh& mesh) {
  const uint32_t n = uint32_t(mesh.triangles.size());
  std::vector<uint8_t> ok(n, 1);

  // Edges: distinct corners, each directed edge once, each undirected edge at most twice.
  std::unordered_map<uint64_t, uint32_t> directed, undirected;
  directed.reserve(size_t(3) * n);
  undirected.reserve(size_t(3) * n / 2 + 1);
  for (uint32_t t = 0; t < n; ++t) {
    const auto& v = mesh.triangles[t];
    if (v[0] == v[1] || v[1] == v[2] || v[2] == v[0]) {
      ok[t] = 0;
      continue;
    }
    bool fits = true;
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = v[k], b = v[(k + 1) % 3];
      fits = fits && !directed.count(edge_key(a, b));
      const auto u = undirected.find(edge_key(std::min(a, b), std::max(a, b)));
      fits = fits && (u == undirected.end() || u->second < 2);
    }
    if (!fits) {
      ok[t] = 0;
      continue;
    }
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = v[k], b = v[(k + 1) % 3];
      directed.emplace(edge_key(a, b), t);
      ++undirected[edge_key(std::min(a, b), std::max(a, b))];
    }
  }

  // Vertex fans: the faces around a vertex, joined when they share an edge at that vertex.
  std::vector<uint32_t> first(mesh.positions.size() + 1, 0);
  for (const auto& v : mesh.triangles)
    for (uint32_t c : v) ++first[c + 1];
  std::partial_sum(first.begin(), first.end(), first.begin());
  std::vector<uint32_t> around(first.back());
  {
    std::vector<uint32_t> fill(first.begin(), first.end() - 1);
    for (uint32_t t = 0; t < n; ++t)
      for (uint32_t c : mesh.triangles[t]) around[fill[c]++] = t;
  }
  std::vector<uint32_t> parent;
  for (bool changed = true; changed;) {
    changed = false;
    for (uint32_t vertex = 0; vertex < mesh.positions.size(); ++vertex) {
      const uint32_t begin = first[vertex], end = first[vertex + 1];
      parent.resize(end - begin);
      std::iota(parent.begin(), parent.end(), 0u);
      // Two faces around this vertex are joined when they hold a common other corner: they
      // then share the edge (vertex, corner).
      std::unordered_map<uint32_t, uint32_t> face_with_corner;
      for (uint32_t i = begin; i < end; ++i) {
        const uint32_t t = around[i];
        if (!ok[t]) continue;
        for (uint32_t c : mesh.triangles[t]) {
          if (c == vertex) continue;
          const auto [it, inserted] = face_with_corner.emplace(c, i - begin);
          if (!inserted) parent[find(parent, i - begin)] = find(parent, it->second);
        }
      }
      // Keep the fan of the earliest face; faces of any other fan become lone triangles.
      uint32_t kept = UINT32_MAX;
      for (uint32_t i = begin; i < end; ++i) {
        if (!ok[around[i]]) continue;
        const uint32_t root = find(parent, i - begin);
        if (kept == UINT32_MAX) kept = root;
        if (root != kept) {
          ok[around[i]] = 0;
          changed = true;
        }
      }
    }
  }
  return ok;
}

}  // namespace qbvh16::compiler
