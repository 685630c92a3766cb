// ray.h - the ray and hit records of the runtimes' query interface.
//
// Both match, byte for byte, the rows of the .npy files of `qbvh16 trace` (spec/qbvh16.md,
// "Ray and hit files"), so a ray buffer can be traced in place.
#pragma once

#include <cstdint>

#include "qbvh16/detail/format.h"

namespace qbvh16 {

struct Ray {
  float org[3];
  float tmin;
  float dir[3];
  float tmax;
};

struct Hit {
  float t;        // +inf on a miss
  float u, v;     // barycentric weights of the triangle's second and third vertices
  uint32_t prim;  // hit id (format.h, kInvalidId on a miss)
};

// A hit of an instanced scene (format 1.5): the instance's hit as a Hit, and the index of the
// instance (InstanceRecord) it belongs to, kInvalidId on a miss. A one-level scene is its own
// one instance: instance 0. Its rows are the hit files' (t, u, v, prim, instance) records.
struct InstanceHit {
  float t;
  float u, v;
  uint32_t prim;      // hit id within the instance's object
  uint32_t instance;  // instance index, kInvalidId on a miss
};

static_assert(sizeof(Ray) == 32, "Ray is a row of 8 float32");
static_assert(sizeof(Hit) == 16, "Hit is a (f4, f4, f4, u4) record");
static_assert(sizeof(InstanceHit) == 20, "InstanceHit is a (f4, f4, f4, u4, u4) record");

}  // namespace qbvh16
