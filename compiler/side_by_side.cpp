// side_by_side.cpp - laying several models out along x in one mesh.
#include "side_by_side.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>

namespace qbvh16::compiler {
namespace {

struct Box {
  std::array<double, 3> lo{INFINITY, INFINITY, INFINITY}, hi{-INFINITY, -INFINITY, -INFINITY};
};

Box bounds(const SourceMesh& m) {
  Box b;
  for (const auto& p : m.positions)
    for (int a = 0; a < 3; ++a) b.lo[a] = std::min(b.lo[a], p[a]), b.hi[a] = std::max(b.hi[a], p[a]);
  return b;
}

}  // namespace

SourceMesh side_by_side(const std::vector<SourceMesh>& models) {
  SourceMesh out;
  uint64_t vertices = 0, triangles = 0;
  for (const SourceMesh& m : models) vertices += m.positions.size(), triangles += m.triangles.size();
  if (vertices > 0xFFFFFFFFull || triangles > 0xFFFFFFFFull)
    throw std::invalid_argument("the models together exceed 2^32 - 1 vertices or triangles");
  out.positions.reserve(vertices);
  out.triangles.reserve(triangles);
  out.triangle_material.reserve(triangles);
  out.material_count = 1;
  double next_x = 0;
  for (const SourceMesh& m : models) {
    const Box b = bounds(m);
    const double extent = std::max({b.hi[0] - b.lo[0], b.hi[1] - b.lo[1], b.hi[2] - b.lo[2]});
    const double scale = extent > 0 ? 1.0 / extent : 1.0;
    // The box's low x at next_x, its centre at y = z = 0.
    const std::array<double, 3> from = {b.lo[0], 0.5 * (b.lo[1] + b.hi[1]), 0.5 * (b.lo[2] + b.hi[2])};
    const uint32_t base = uint32_t(out.positions.size());
    for (const auto& p : m.positions)
      out.positions.push_back({next_x + (p[0] - from[0]) * scale, (p[1] - from[1]) * scale, (p[2] - from[2]) * scale});
    for (const auto& t : m.triangles) out.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
    out.triangle_material.insert(out.triangle_material.end(), m.triangle_material.begin(), m.triangle_material.end());
    out.material_count = std::max(out.material_count, m.material_count);
    next_x += (b.hi[0] - b.lo[0]) * scale + 0.1;
  }
  return out;
}

}  // namespace qbvh16::compiler
