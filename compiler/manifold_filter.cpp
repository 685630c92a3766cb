// manifold_filter.cpp - edge rules in one pass, then vertex fans until nothing changes
// (dropping a face can split a fan in two, so one pass is not enough).
#include "manifold_filter.h"

#include <algorithm>
#include <numeric>
#include <utility>

namespace qbvh16::compiler {
namespace {

// The undirected edges met so far, each with the directions in which accepted faces use it:
// one flat table, open addressing with linear probing (a hash map node per edge, and a map per
// vertex below, made this filter the slowest part of quad pairing). Deterministic: what a
// lookup returns does not depend on where the entry sits.
class EdgeTable {
 public:
  explicit EdgeTable(size_t edges) { resize(edges); }

  // Room for `more` new edges without moving the entries (so references stay valid).
  void reserve_more(size_t more) {
    if (2 * (used_ + more) > keys_.size()) resize(2 * (used_ + more));
  }

  // The directions in which edge {a, b} (a != b) is used, bit 0 as (low, high) and bit 1 as
  // (high, low); created 0 the first time (within reserve_more's room).
  uint8_t& directions(uint32_t a, uint32_t b) {
    const uint64_t key = uint64_t(std::min(a, b)) << 32 | std::max(a, b);  // never kEmpty: a != b
    const size_t slot = find_slot(key);
    if (keys_[slot] == kEmpty) {
      keys_[slot] = key;
      ++used_;
    }
    return directions_[slot];
  }

 private:
  static constexpr uint64_t kEmpty = ~uint64_t(0);

  size_t find_slot(uint64_t key) const {
    size_t slot = size_t((key * 0x9E3779B97F4A7C15ull) >> 32) & mask_;
    while (keys_[slot] != key && keys_[slot] != kEmpty) slot = (slot + 1) & mask_;
    return slot;
  }

  // At least twice `edges` slots (at most half full), the entries moved over.
  void resize(size_t edges) {
    size_t slots = 16;
    while (slots < 2 * edges) slots *= 2;
    std::vector<uint64_t> keys(slots, kEmpty);
    std::vector<uint8_t> directions(slots, 0);
    keys.swap(keys_);
    directions.swap(directions_);
    mask_ = slots - 1;
    for (size_t i = 0; i < keys.size(); ++i) {
      if (keys[i] == kEmpty) continue;
      const size_t slot = find_slot(keys[i]);
      keys_[slot] = keys[i];
      directions_[slot] = directions[i];
    }
  }

  std::vector<uint64_t> keys_;
  std::vector<uint8_t> directions_;
  size_t mask_ = 0, used_ = 0;
};

uint8_t direction_bit(uint32_t a, uint32_t b) { return a < b ? 1 : 2; }

// Union-find over the faces around one vertex.
uint32_t find(std::vector<uint32_t>& parent, uint32_t x) {
  while (parent[x] != x) x = parent[x] = parent[parent[x]];
  return x;
}

}  // namespace

std::vector<uint8_t> manifold_triangles(const SourceMesh& mesh) {
  const uint32_t n = uint32_t(mesh.triangles.size());
  std::vector<uint8_t> ok(n, 1);

  // Edges: distinct corners, each directed edge once (so each undirected edge at most twice).
  EdgeTable edges(size_t(3) * n / 2 + 1);
  for (uint32_t t = 0; t < n; ++t) {
    const auto& v = mesh.triangles[t];
    if (v[0] == v[1] || v[1] == v[2] || v[2] == v[0]) {
      ok[t] = 0;
      continue;
    }
    edges.reserve_more(3);
    uint8_t* used[3];
    bool fits = true;
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = v[k], b = v[(k + 1) % 3];
      used[k] = &edges.directions(a, b);  // the three edges are distinct, and the table does not move here
      fits = fits && (*used[k] & direction_bit(a, b)) == 0;
    }
    if (!fits) {
      ok[t] = 0;
      continue;
    }
    for (int k = 0; k < 3; ++k) *used[k] |= direction_bit(v[k], v[(k + 1) % 3]);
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
  std::vector<std::pair<uint32_t, uint32_t>> corners;  // (other corner, face's place around the vertex)
  for (bool changed = true; changed;) {
    changed = false;
    for (uint32_t vertex = 0; vertex < mesh.positions.size(); ++vertex) {
      const uint32_t begin = first[vertex], end = first[vertex + 1];
      parent.resize(end - begin);
      std::iota(parent.begin(), parent.end(), 0u);
      // Two faces around this vertex are joined when they hold a common other corner: they
      // then share the edge (vertex, corner). Sorted by corner, such faces are neighbours.
      corners.clear();
      for (uint32_t i = begin; i < end; ++i) {
        const uint32_t t = around[i];
        if (!ok[t]) continue;
        for (uint32_t c : mesh.triangles[t])
          if (c != vertex) corners.emplace_back(c, i - begin);
      }
      std::sort(corners.begin(), corners.end());
      for (size_t k = 1; k < corners.size(); ++k)
        if (corners[k].first == corners[k - 1].first)
          parent[find(parent, corners[k].second)] = find(parent, corners[k - 1].second);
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
