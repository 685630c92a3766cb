// instance_transform.h - between world space and an instance's object (spec/qbvh16.md,
// "Instanced scenes", format 1.5): the ray transform every reader applies before it traces an
// instance's object, written once for the CPU and CUDA runtimes.
#pragma once

#include "qbvh16/detail/format.h"
#include "qbvh16/detail/host_device.h"
#include "qbvh16/ray.h"

namespace qbvh16 {

// Row a of the 3x4 map m applied to (x, y, z, w): the products rounded one by one and summed
// left to right, with no fused multiply-add (-ffp-contract=off, nvcc -fmad=false), so that both
// runtimes round alike. A direction has w = 0: its translation is not added at all (adding 0
// could turn a -0 into +0, which moves no hit but would make the rule harder to state).
QBVH16_HD float transform_row(const float m[4], const float p[3]) { return (m[0] * p[0] + m[1] * p[1]) + m[2] * p[2]; }

// The world ray in instance `inst`'s object: origin and direction by to_object, the interval
// kept. An affine map keeps a ray's parameter, so a hit at t in the object is the world ray's
// hit at t, and its barycentric weights are the same too. A non-finite result (a transform that
// overflows the ray) gives a ray that misses, as a NaN ray does in one level.
QBVH16_HD Ray instance_ray(const InstanceRecord& inst, const Ray& world) {
  Ray local = world;
  for (int a = 0; a < 3; ++a) {
    local.org[a] = transform_row(inst.to_object[a], world.org) + inst.to_object[a][3];
    local.dir[a] = transform_row(inst.to_object[a], world.dir);
  }
  return local;
}

}  // namespace qbvh16
