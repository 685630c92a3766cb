// rays.h - ray sets for rendering, testing and benchmarking, all deterministic.
#pragma once

#include <cstdint>
#include <vector>

#include "qbvh16/ray.h"

namespace qbvh16::tools {

struct Camera {
  float eye[3];
  float forward[3], right[3], up[3];  // orthonormal
  float tan_half_fov_y;
};

// Looks at the centre of the box from above the +x+z diagonal, far enough back that the
// bounding sphere fits the vertical field of view.
Camera auto_camera(const double lo[3], const double hi[3], float fov_y_degrees = 40.0f);

// One ray per pixel centre, rows from the top: ray i is pixel (i % width, i / width).
std::vector<Ray> camera_rays(const Camera& camera, int width, int height);

// Origins uniform in the box grown by a quarter of its diagonal on every side, directions
// uniform on the sphere, tmin = 0, tmax = +inf. The same seed gives the same rays anywhere.
std::vector<Ray> random_rays(const double lo[3], const double hi[3], uint64_t count, uint64_t seed);

}  // namespace qbvh16::tools
