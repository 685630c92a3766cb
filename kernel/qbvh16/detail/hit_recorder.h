// hit_recorder.h - what a traversal does with the triangles it tests: keep the nearest hit (a
// tie: the smaller id), or stop at the first (an any-hit query). Both runtimes, every layout.
#pragma once

#include <cstdint>

#include "qbvh16/detail/format.h"
#include "qbvh16/detail/host_device.h"
#include "qbvh16/detail/intersect.h"
#include "qbvh16/ray.h"

namespace qbvh16 {

// Boxes are culled against the best hit's distance plus this fraction of it. The slab
// distances and the triangle's distance are rounded differently, so a box whose face holds the
// hit point can appear to start an ulp or a few beyond the hit; without slack, a triangle in it
// at an equal distance but with a smaller id would be skipped, and the result would depend on
// the visiting order. The slack is far above those roundings and costs nothing measurable.
constexpr float kCullSlack = 0x1.0p-12f;

QBVH16_HD float cull_distance(float t) { return t + abs_float(t) * kCullSlack; }

// What the traversal does with each candidate triangle; returns true to stop (any-hit).
struct HitRecorder {
  bool any_hit;
  Hit best;
  float tmax;  // the ray's tmax, then the best hit's distance
  float cull;  // cull_distance(tmax): boxes entered beyond it cannot hold a better hit

  // Nothing found yet on `ray`.
  QBVH16_HD static HitRecorder start(const Ray& ray, bool any_hit) {
    return HitRecorder{any_hit, Hit{kInfinity, 0.0f, 0.0f, kInvalidId}, ray.tmax, cull_distance(ray.tmax)};
  }

  // A hit h of triangle id, found with this tmax: kept if it is the nearest so far (a tie: the
  // smaller id).
  QBVH16_HD bool offer(const TriangleHit& h, uint32_t id) {
    if (h.t < best.t || (h.t == best.t && id < best.prim)) {
      best.t = h.t;
      best.u = h.u;
      best.v = h.v;
      best.prim = id;
      tmax = h.t;
      cull = cull_distance(h.t);
    }
    return any_hit;
  }

  QBVH16_HD bool record(const RayPrecomp& r, const ShearedVertex& a, const ShearedVertex& b,
                        const ShearedVertex& c, uint32_t id) {
    TriangleHit h;
    return intersect_sheared(r, a, b, c, tmax, &h) && offer(h, id);
  }

  // Quad q's two triangles (p0, p1, p2) and (p0, p2, p3), ids 2q and 2q + 1, from its sheared
  // corners; a lone triangle has no second. A quad whose corners are separated from the ray is
  // neither triangle's hit: the callers drop it before they come here.
  QBVH16_HD bool record_quad(const RayPrecomp& r, const ShearedVertex p[4], bool lone, uint32_t q) {
    if (record(r, p[0], p[1], p[2], 2 * q)) return true;
    return !lone && record(r, p[0], p[2], p[3], 2 * q + 1);
  }
};

}  // namespace qbvh16
