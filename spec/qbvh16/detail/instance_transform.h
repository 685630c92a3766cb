// instance_transform.h - between world space and an instance's object (spec/qbvh16.md,
// "Instanced scenes", format 1.5): the ray transform every reader applies before it traces an
// instance's object, written once for the CPU and CUDA runtimes.
#pragma once

#include "qbvh16/detail/format.h"
#include "qbvh16/detail/host_device.h"
#include "qbvh16/ray.h"

namespace qbvh16 {

// Row a of the 3x4 map m's linear part applied to (x, y, z): the products rounded one by one and
// summed left to right, with no fused multiply-add (-ffp-contract=off, nvcc -fmad=false), so
// that both runtimes round alike. A point then adds its translation m[3]; a direction has none.
QBVH16_HD float transform_row(const float m[4], const float p[3]) { return (m[0] * p[0] + m[1] * p[1]) + m[2] * p[2]; }

// Whether x is finite, without library maths: x - x is 0 for a finite x, NaN otherwise.
QBVH16_HD bool is_finite_float(float x) { return x - x == 0.0f; }

// The world ray in instance `inst`'s object: origin and direction by to_object, the interval
// kept. An affine map keeps a ray's parameter, so a hit at t in the object is the world ray's
// hit at t, and its barycentric weights are the same too. A ray the map takes out of float's
// range (an origin or direction component infinite or NaN) is a defined miss (spec 7.8): its
// direction is made 0.
QBVH16_HD Ray instance_ray(const InstanceRecord& inst, const Ray& world) {
  Ray local = world;
  bool finite = true;
  for (int a = 0; a < 3; ++a) {
    local.org[a] = transform_row(inst.to_object[a], world.org) + inst.to_object[a][3];
    local.dir[a] = transform_row(inst.to_object[a], world.dir);
    finite = finite && is_finite_float(local.org[a]) && is_finite_float(local.dir[a]);
  }
  if (!finite)
    for (int a = 0; a < 3; ++a) local.dir[a] = 0.0f;
  return local;
}

}  // namespace qbvh16
