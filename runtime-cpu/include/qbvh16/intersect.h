// intersect.h - ray set-up, the slab test and the watertight ray/triangle test.
//
// Shared by the CPU and CUDA runtimes (host_device.h). The triangle test is the watertight one
// of Woop, Benthin and Wald, "Watertight Ray/Triangle Intersection" (JCGT 2013): the ray is
// sheared so that it runs along +z, and the three edge functions are evaluated in 2D, falling
// back to double precision when one of them is exactly zero. Edges shared by two triangles are
// then never missed by both, whatever the rounding.
#pragma once

#include <cstdint>

#include "qbvh16/host_device.h"
#include "qbvh16/ray.h"

namespace qbvh16 {

constexpr float kInfinity = __builtin_huge_valf();

// Ize's bound for a robust slab test (pbrt-v4, "Robust ray-bounds intersection"): the far
// distance is pushed out by at least 2 gamma(3) = 6 * 2^-24 of its magnitude (plus rounding),
// so that rounding in the slab distances never rejects a box the ray touches. 2^-21 is above
// that. Added as a fraction of |t_far| so that it widens negative distances too.
constexpr float kSlabFarSlack = 0x1.0p-21f;

QBVH16_HD float min_float(float a, float b) { return b < a ? b : a; }
QBVH16_HD float max_float(float a, float b) { return b > a ? b : a; }
QBVH16_HD float abs_float(float a) { return a < 0.0f ? -a : a; }
QBVH16_HD bool is_nan(float a) { return !(a == a); }

// v[k] for a run-time k. On the GPU by selection, which keeps v in registers where indexing
// would move it to local memory; on the CPU by indexing, which is faster there. The value is
// the same either way: only how it is fetched differs.
QBVH16_HD float component(const float v[3], int k) {
#if defined(__CUDA_ARCH__)
  return k == 0 ? v[0] : (k == 1 ? v[1] : v[2]);
#else
  return v[k];
#endif
}

// Per-ray constants, computed once before traversal.
struct RayPrecomp {
  float org[3];
  float inv_dir[3];     // 1/dir, +-inf for a zero component
  float tmin;
  int kx, ky, kz;       // shear permutation: kz is the dimension where |dir| is largest
  float sx, sy, sz;     // shear constants
};

// Returns false for a ray that can hit nothing: a NaN anywhere, a zero direction, or
// tmin > tmax. Such a ray is a defined miss (spec/qbvh16.md, "Queries").
QBVH16_HD bool prepare_ray(const Ray& ray, RayPrecomp* r) {
  bool nan = is_nan(ray.tmin) || is_nan(ray.tmax);
  for (int a = 0; a < 3; ++a) nan = nan || is_nan(ray.org[a]) || is_nan(ray.dir[a]);
  if (nan || !(ray.tmin <= ray.tmax)) return false;
  const float ad[3] = {abs_float(ray.dir[0]), abs_float(ray.dir[1]), abs_float(ray.dir[2])};
  int kz = 0;
  if (ad[1] > ad[kz]) kz = 1;
  if (ad[2] > ad[kz]) kz = 2;
  if (ad[kz] == 0.0f) return false;
  int kx = kz + 1 == 3 ? 0 : kz + 1;
  int ky = kx + 1 == 3 ? 0 : kx + 1;
  if (ray.dir[kz] < 0.0f) {  // keep the winding, so the sign of the edge functions is meaningful
    const int swap = kx;
    kx = ky;
    ky = swap;
  }
  for (int a = 0; a < 3; ++a) {
    r->org[a] = ray.org[a];
    r->inv_dir[a] = 1.0f / ray.dir[a];
  }
  r->tmin = ray.tmin;
  r->kx = kx;
  r->ky = ky;
  r->kz = kz;
  r->sx = ray.dir[kx] / ray.dir[kz];
  r->sy = ray.dir[ky] / ray.dir[kz];
  r->sz = 1.0f / ray.dir[kz];
  return true;
}

// Slab test against [lo, hi]. On a hit, *t_entry is where the ray enters the box, clamped to
// tmin. A zero direction component gives 0 * inf = NaN for an origin on the slab plane: the
// comparisons below are written so that a NaN leaves the interval as it was, which is the right
// answer (the ray runs inside the closed slab).
QBVH16_HD bool intersect_box(const RayPrecomp& r, const float lo[3], const float hi[3],
                             float tmax, float* t_entry) {
  float t0 = r.tmin;
  float t1 = tmax;
  for (int a = 0; a < 3; ++a) {
    const float d_lo = lo[a] - r.org[a];
    const float d_hi = hi[a] - r.org[a];
    float t_near = d_lo * r.inv_dir[a];
    float t_far = d_hi * r.inv_dir[a];
    if (t_near > t_far) {
      const float swap = t_near;
      t_near = t_far;
      t_far = swap;
    }
    t_far = t_far + abs_float(t_far) * kSlabFarSlack;
    t0 = t_near > t0 ? t_near : t0;
    t1 = t_far < t1 ? t_far : t1;
  }
  *t_entry = t0;
  return t0 <= t1;
}

struct TriangleHit {
  float t, u, v;
};

// Watertight ray/triangle test. Accepts hits with tmin <= t <= tmax, either facing.
// u and v weight p1 and p2: the hit point is (1 - u - v) p0 + u p1 + v p2.
QBVH16_HD bool intersect_triangle(const RayPrecomp& r, const float p0[3], const float p1[3],
                                  const float p2[3], float tmax, TriangleHit* hit) {
  const int kx = r.kx, ky = r.ky, kz = r.kz;
  // Vertices relative to the origin, in the permuted axes.
  const float ox = component(r.org, kx), oy = component(r.org, ky), oz = component(r.org, kz);
  const float a_x = component(p0, kx) - ox, a_y = component(p0, ky) - oy, a_z = component(p0, kz) - oz;
  const float b_x = component(p1, kx) - ox, b_y = component(p1, ky) - oy, b_z = component(p1, kz) - oz;
  const float c_x = component(p2, kx) - ox, c_y = component(p2, ky) - oy, c_z = component(p2, kz) - oz;
  // Shear so the ray runs along +z.
  const float ax = a_x - r.sx * a_z, ay = a_y - r.sy * a_z;
  const float bx = b_x - r.sx * b_z, by = b_y - r.sy * b_z;
  const float cx = c_x - r.sx * c_z, cy = c_y - r.sy * c_z;
  // Edge functions.
  float u = cx * by - cy * bx;
  float v = ax * cy - ay * cx;
  float w = bx * ay - by * ax;
  if (u == 0.0f || v == 0.0f || w == 0.0f) {
    // On an edge at float precision: decide in double, where these products are exact.
    const double ud = double(cx) * double(by) - double(cy) * double(bx);
    const double vd = double(ax) * double(cy) - double(ay) * double(cx);
    const double wd = double(bx) * double(ay) - double(by) * double(ax);
    if ((ud < 0.0 || vd < 0.0 || wd < 0.0) && (ud > 0.0 || vd > 0.0 || wd > 0.0)) return false;
    u = float(ud);
    v = float(vd);
    w = float(wd);
  } else if ((u < 0.0f || v < 0.0f || w < 0.0f) && (u > 0.0f || v > 0.0f || w > 0.0f)) {
    return false;
  }
  const float det = u + v + w;
  if (det == 0.0f) return false;
  // Scaled hit distance.
  const float az = r.sz * a_z, bz = r.sz * b_z, cz = r.sz * c_z;
  const float t_scaled = u * az + v * bz + w * cz;
  const float inv_det = 1.0f / det;
  const float t = t_scaled * inv_det;
  if (!(t >= r.tmin && t <= tmax)) return false;
  hit->t = t;
  hit->u = v * inv_det;
  hit->v = w * inv_det;
  return true;
}

}  // namespace qbvh16
