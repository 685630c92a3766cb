// aabb.h - the axis-aligned box the builder and quantizer work with.
#pragma once

#include <algorithm>
#include <limits>

namespace qbvh16::compiler {

struct Aabb {
  float lo[3] = {std::numeric_limits<float>::infinity(), std::numeric_limits<float>::infinity(),
                 std::numeric_limits<float>::infinity()};
  float hi[3] = {-std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity(),
                 -std::numeric_limits<float>::infinity()};

  bool empty() const { return lo[0] > hi[0]; }
  void grow(const float p[3]) {
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], p[a]);
      hi[a] = std::max(hi[a], p[a]);
    }
  }
  void grow(const Aabb& b) {
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], b.lo[a]);
      hi[a] = std::max(hi[a], b.hi[a]);
    }
  }
  // Half the surface area, in double so that large scenes keep their SAH resolution.
  double half_area() const {
    if (empty()) return 0.0;
    const double dx = double(hi[0]) - lo[0], dy = double(hi[1]) - lo[1], dz = double(hi[2]) - lo[2];
    return dx * dy + dy * dz + dz * dx;
  }
  float centroid(int a) const { return 0.5f * lo[a] + 0.5f * hi[a]; }
};

}  // namespace qbvh16::compiler
