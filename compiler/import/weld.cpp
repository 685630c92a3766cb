// weld.cpp - merge bit-identical positions and renumber vertices in order of first use.
//
// Welding on the exact bits (not an epsilon) keeps the operation exact and transitive: two
// vertices merge only if no consumer could tell them apart. -0.0 and +0.0 compare equal as
// numbers and describe the same point, so they are folded together before hashing.

#include <cstring>
#include <limits>
#include <string>
#include <unordered_map>

#include "import.h"

namespace qbvh16::compiler {
namespace {

using Key = std::array<uint64_t, 3>;

uint64_t canonical_bits(double v) {
  if (v == 0.0) v = 0.0;  // turns -0.0 into +0.0
  uint64_t bits;
  std::memcpy(&bits, &v, sizeof bits);
  return bits;
}

struct KeyHash {
  size_t operator()(const Key& k) const {
    // splitmix64-style mixing of the three words; quality matters because coordinates on a
    // regular grid share most of their bits.
    uint64_t h = 0x9E3779B97F4A7C15ull;
    for (uint64_t w : k) {
      h ^= w + 0x9E3779B97F4A7C15ull + (h << 6) + (h >> 2);
      h ^= h >> 31;
      h *= 0xBF58476D1CE4E5B9ull;
      h ^= h >> 29;
    }
    return static_cast<size_t>(h);
  }
};

}  // namespace

void weld_positions(SourceMesh& mesh) {
  constexpr uint32_t kUnset = std::numeric_limits<uint32_t>::max();
  const size_t n = mesh.positions.size();
  // remap[old] is the welded index, assigned lazily when a triangle first uses `old`, so that
  // the hash map sees each input vertex once rather than once per corner.
  std::vector<uint32_t> remap(n, kUnset);
  std::unordered_map<Key, uint32_t, KeyHash> by_bits;
  by_bits.reserve(n);
  std::vector<std::array<double, 3>> welded;
  welded.reserve(n);

  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    for (uint32_t& corner : mesh.triangles[t]) {
      if (corner >= n) {
        throw ImportError("weld_positions: triangle " + std::to_string(t) + " references vertex " +
                          std::to_string(corner) + ", the mesh has " + std::to_string(n));
      }
      uint32_t& id = remap[corner];
      if (id == kUnset) {
        const auto& p = mesh.positions[corner];
        Key key{canonical_bits(p[0]), canonical_bits(p[1]), canonical_bits(p[2])};
        auto [it, inserted] = by_bits.emplace(key, static_cast<uint32_t>(welded.size()));
        if (inserted) welded.push_back(p);
        id = it->second;
      }
      corner = id;
    }
  }
  mesh.positions = std::move(welded);
}

}  // namespace qbvh16::compiler
