// subdivide.cpp - one pass per level over the triangles; midpoints shared through an edge map,
// numbered in order of first use, so the output depends only on the input.
#include "subdivide.h"

#include <stdexcept>
#include <unordered_map>

namespace qbvh16::compiler {
namespace {

void subdivide_once(SourceMesh& mesh) {
  const uint64_t triangles = mesh.triangles.size();
  if (4 * triangles > 0xFFFFFFFFull || mesh.positions.size() + 3 * triangles > 0xFFFFFFFFull)
    throw std::invalid_argument("subdivision would exceed 2^32 triangles or vertices");
  std::unordered_map<uint64_t, uint32_t> midpoint;
  midpoint.reserve(size_t(triangles * 3 / 2 + 16));
  auto middle = [&](uint32_t a, uint32_t b) {
    const uint64_t key = a < b ? (uint64_t(a) << 32 | b) : (uint64_t(b) << 32 | a);
    const auto [it, inserted] = midpoint.emplace(key, uint32_t(mesh.positions.size()));
    if (inserted) {
      const auto& p = mesh.positions[a];
      const auto& q = mesh.positions[b];
      mesh.positions.push_back({0.5 * p[0] + 0.5 * q[0], 0.5 * p[1] + 0.5 * q[1], 0.5 * p[2] + 0.5 * q[2]});
    }
    return it->second;
  };
  std::vector<std::array<uint32_t, 3>> out;
  std::vector<uint32_t> material;
  out.reserve(4 * triangles);
  material.reserve(4 * triangles);
  for (uint64_t t = 0; t < triangles; ++t) {
    const auto [a, b, c] = mesh.triangles[t];
    const uint32_t ab = middle(a, b), bc = middle(b, c), ca = middle(c, a);
    out.push_back({a, ab, ca});
    out.push_back({ab, b, bc});
    out.push_back({ca, bc, c});
    out.push_back({ab, bc, ca});
    for (int k = 0; k < 4; ++k) material.push_back(mesh.triangle_material[t]);
  }
  mesh.triangles = std::move(out);
  mesh.triangle_material = std::move(material);
}

}  // namespace

void subdivide(SourceMesh& mesh, unsigned levels) {
  for (unsigned i = 0; i < levels; ++i) subdivide_once(mesh);
}

}  // namespace qbvh16::compiler
