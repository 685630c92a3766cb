// scene_frame.h - between world space and a framed file's local space (spec/qbvh16.md,
// "Scene frame", format 1.2): the transforms every reader applies around its traversal, and
// the identity for a file without a frame.
#pragma once

#include "qbvh16/detail/format.h"
#include "qbvh16/detail/host_device.h"
#include "qbvh16/detail/scene_view.h"
#include "qbvh16/ray.h"

namespace qbvh16 {

// The world ray in the scene's frame (spec/qbvh16.md, "Scene frame"): the origin moved and
// scaled in double, the interval scaled (exactly, short of overflow), the direction kept, so
// that t_world = t_local * 2^exponent. NaNs stay NaNs, so defined misses stay misses. The ray
// as it is for a file without a frame.
QBVH16_HD Ray ray_to_local(const SceneView& s, const Ray& world) {
  if (!s.framed) return world;
  Ray local = world;
  for (int a = 0; a < 3; ++a) local.org[a] = float((double(world.org[a]) - s.frame_origin[a]) * s.frame_to_local);
  local.tmin = float(double(world.tmin) * s.frame_to_local);
  local.tmax = float(double(world.tmax) * s.frame_to_local);
  return local;
}

// A hit of ray_to_local(world) back in world units (as it is without a frame). Scaling back is
// exact short of overflow or denormals; the clamp keeps [tmin, tmax] inclusive even then.
QBVH16_HD Hit hit_to_world(const SceneView& s, const Ray& world, Hit hit) {
  if (!s.framed || hit.prim == kInvalidId) return hit;
  hit.t = float(double(hit.t) * s.frame_to_world);
  hit.t = hit.t < world.tmin ? world.tmin : (hit.t > world.tmax ? world.tmax : hit.t);
  return hit;
}

// A stored (local) point in world coordinates, for tools that compare with the source.
QBVH16_HD void point_to_world(const SceneView& s, const float local[3], double world[3]) {
  for (int a = 0; a < 3; ++a) world[a] = s.frame_origin[a] + double(local[a]) * s.frame_to_world;
}

}  // namespace qbvh16
