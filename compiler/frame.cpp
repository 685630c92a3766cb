// frame.cpp - choosing the scene frame and moving the mesh into it.
#include "frame.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace qbvh16::compiler {
double SceneBox::extent() const { return std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]}); }

double SceneBox::diagonal() const {
  double d2 = 0;
  for (int a = 0; a < 3; ++a) d2 += (hi[a] - lo[a]) * (hi[a] - lo[a]);
  return std::sqrt(d2);
}

SceneBox bounds_of(const SourceMesh& mesh) {
  SceneBox b{{INFINITY, INFINITY, INFINITY}, {-INFINITY, -INFINITY, -INFINITY}};
  for (const auto& p : mesh.positions)
    for (int a = 0; a < 3; ++a) {
      b.lo[a] = std::min(b.lo[a], p[a]);
      b.hi[a] = std::max(b.hi[a], p[a]);
    }
  return b;
}

bool frame_is_needed(const SceneBox& b) {
  const double extent = b.extent();
  double centre = 0;
  for (int a = 0; a < 3; ++a) centre = std::max(centre, std::fabs(b.centre(a)));
  return extent > 0x1p16 || extent < 0x1p-16 || centre > 0x1p8 * extent;
}

FrameChoice choose_frame(const SourceMesh& mesh, const SceneBox& b, FramePolicy policy) {
  const double float_max = std::numeric_limits<float>::max();
  for (const auto& p : mesh.positions)
    for (int a = 0; a < 3; ++a)
      if (!(std::fabs(p[a]) <= float_max))
        throw std::invalid_argument("a vertex coordinate (" + std::to_string(p[a]) +
                                    ") is not finite or beyond the float range, which rays cannot reach");
  FrameChoice choice;
  const bool needed = frame_is_needed(b);
  if (policy == FramePolicy::Never) {
    if (needed)
      throw std::invalid_argument(
          "the scene needs a frame (its size or its distance from the origin is beyond what world-space "
          "float coordinates hold); compile without --frame never");
    return choice;
  }
  if (policy == FramePolicy::Auto && !needed) return choice;
  int exponent = 0;
  if (b.extent() > 0) std::frexp(b.extent(), &exponent);  // extent = m * 2^exponent, m in [0.5, 1)
  if (exponent < -kMaxFrameExponent || exponent > kMaxFrameExponent)
    throw std::invalid_argument("the scene's extent " + std::to_string(b.extent()) + " is beyond the frame's range");
  choice.framed = true;
  for (int a = 0; a < 3; ++a) choice.frame.origin[a] = b.centre(a);
  choice.frame.exponent = exponent;
  return choice;
}

SourceMesh to_local(const SourceMesh& mesh, const SceneFrame& frame) {
  SourceMesh local = mesh;
  const double to_local = std::ldexp(1.0, -frame.exponent);
  for (auto& p : local.positions)
    for (int a = 0; a < 3; ++a) p[a] = (p[a] - frame.origin[a]) * to_local;
  return local;
}

}  // namespace qbvh16::compiler
