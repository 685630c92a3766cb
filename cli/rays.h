// rays.h - ray sets for rendering, testing and benchmarking, all deterministic.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "qbvh16/ray.h"
#include "qbvh16/scene.h"

namespace qbvh16::tools {

struct Camera {
  float eye[3];
  float forward[3], right[3], up[3];  // orthonormal
  float tan_half_fov_y;
};

// Looks at the centre of the box from above the +x+z diagonal, far enough back that the
// bounding sphere fits the vertical field of view.
Camera auto_camera(const double lo[3], const double hi[3], float fov_y_degrees = 40.0f);

// A triangle whose geometric normal is the hit's, for shading and bounce rays: the decoded
// triangle of a one-level file (as stored: a frame only scales and shifts it), or an instance's
// triangle in world space relative to its first corner.
Triangle normal_triangle(const Scene& scene, const InstanceHit& hit);

// One ray per pixel centre, rows from the top: ray i is pixel (i % width, i / width).
std::vector<Ray> camera_rays(const Camera& camera, int width, int height);

// Origins uniform in the box grown by a quarter of its diagonal on every side, directions
// uniform on the sphere, tmin = 0, tmax = +inf. The same seed gives the same rays anywhere.
std::vector<Ray> random_rays(const double lo[3], const double hi[3], uint64_t count, uint64_t seed);

// The secondary rays of a path tracer, from where the camera rays of a width x height image hit
// (cycling over those hits until `count` rays are made). Origins are the hit points; tmin is
// 1e-5 of the scene diagonal, so a ray does not find the surface it starts on.
//   diffuse: cosine-weighted directions about the geometric normal, on the camera's side;
//   shadow:  towards a point light above the scene, tmax = 1 (the light itself is not hit).
std::vector<Ray> diffuse_rays(const Scene& scene, int width, int height, uint64_t count, uint64_t seed);
std::vector<Ray> shadow_rays(const Scene& scene, int width, int height, uint64_t count, uint64_t seed);

// Rays from random origins aimed exactly at decoded vertices and edge midpoints of the file's
// triangles, where cracks and rounding show; tmax = +inf.
std::vector<Ray> feature_rays(const Scene& scene, uint64_t count, uint64_t seed);

// The ray set named `kind` (camera, random, diffuse, shadow, edges) for a scene, as `qbvh16 rays`
// and the Python package's Scene.rays make it: camera rays from auto_camera, width x height;
// the others `count` of them from `seed`. Throws std::invalid_argument for another kind.
std::vector<Ray> ray_set(const Scene& scene, const std::string& kind, int width, int height, uint64_t count,
                         uint64_t seed);

}  // namespace qbvh16::tools
