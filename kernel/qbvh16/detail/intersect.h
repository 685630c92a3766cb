// intersect.h - ray set-up, the slab test and the watertight ray/triangle test.
//
// Shared by the CPU and CUDA runtimes (host_device.h). The triangle test is the watertight one
// of Woop, Benthin and Wald, "Watertight Ray/Triangle Intersection" (JCGT 2013): the ray is
// sheared so that it runs along +z, and the three edge functions are evaluated in 2D, falling
// back to double precision when one of them is exactly zero. Edges shared by two triangles are
// then never missed by both, whatever the rounding.
#pragma once

#include <cstdint>

#include "qbvh16/detail/host_device.h"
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

// a < b ? a : b and a > b ? a : b, exactly so (a NaN in either gives b): one instruction each
// on SSE (minps, maxps), which implement precisely these selections.
QBVH16_HD float less_of(float a, float b) { return a < b ? a : b; }
QBVH16_HD float greater_of(float a, float b) { return a > b ? a : b; }

// Slab test against [lo, hi], written once for one box (F = float, both runtimes) and for
// several boxes at a time (F = a CPU lane type, lanes4.h): each lane does the float operations
// (up to the sign of a zero far distance, which only comparisons read: lanes4.h, abs_float),
// so a box is entered or not, at the same distance, whichever way it is tested. On a hit,
// t_entry is where the ray enters the box, clamped to tmin. A zero direction component gives
// 0 * inf = NaN for an origin on the slab plane: the comparisons below are written so that a
// NaN leaves the interval as it was, which is the right answer (the ray runs inside the closed
// slab).
template <class F>
QBVH16_HD auto intersect_slabs(const F org[3], const F inv_dir[3], F tmin, const F lo[3], const F hi[3],
                               F tmax, F* t_entry) {
  F t0 = tmin;
  F t1 = tmax;
  for (int a = 0; a < 3; ++a) {
    const F t_lo = (lo[a] - org[a]) * inv_dir[a];
    const F t_hi = (hi[a] - org[a]) * inv_dir[a];
    const F t_near = less_of(t_hi, t_lo);   // the two swapped if t_lo > t_hi
    F t_far = greater_of(t_lo, t_hi);
    t_far = t_far + abs_float(t_far) * F(kSlabFarSlack);
    t0 = greater_of(t_near, t0);
    t1 = less_of(t_far, t1);
  }
  *t_entry = t0;
  return t0 <= t1;
}

// The ray's slab test on boxes of lane type F: one box (F = float) or a lane of boxes each.
template <class F>
QBVH16_HD auto intersect_boxes(const RayPrecomp& r, const F lo[3], const F hi[3], float tmax, F* t_entry) {
  const F org[3] = {F(r.org[0]), F(r.org[1]), F(r.org[2])};
  const F inv_dir[3] = {F(r.inv_dir[0]), F(r.inv_dir[1]), F(r.inv_dir[2])};
  return intersect_slabs<F>(org, inv_dir, F(r.tmin), lo, hi, F(tmax), t_entry);
}

QBVH16_HD bool intersect_box(const RayPrecomp& r, const float lo[3], const float hi[3],
                             float tmax, float* t_entry) {
  return intersect_boxes<float>(r, lo, hi, tmax, t_entry);
}

struct TriangleHit {
  float t, u, v;
};

// A vertex in the ray's sheared space: relative to the origin, axes permuted so the ray runs
// along z, x and y sheared onto the ray's line, z scaled by sz. A quad's two triangles share
// two vertices, so a quad is sheared once (four vertices) and tested as two triangles; the
// values are the same whether a vertex is sheared for one triangle or for both. Over a float
// type F, so that the CPU can shear a quad's four corners in four lanes (lanes4.h) with each
// lane's arithmetic the same as for one vertex.
template <class F>
struct ShearedT {
  F x, y, z;
};
using ShearedVertex = ShearedT<float>;

// p_kx, p_ky, p_kz are the vertex's coordinates on the ray's axes kx, ky, kz.
template <class F>
QBVH16_HD ShearedT<F> shear_permuted(const RayPrecomp& r, F p_kx, F p_ky, F p_kz) {
  const F rel_x = p_kx - F(component(r.org, r.kx));
  const F rel_y = p_ky - F(component(r.org, r.ky));
  const F rel_z = p_kz - F(component(r.org, r.kz));
  return {rel_x - F(r.sx) * rel_z, rel_y - F(r.sy) * rel_z, F(r.sz) * rel_z};
}

QBVH16_HD ShearedVertex shear_vertex(const RayPrecomp& r, const float p[3]) {
  return shear_permuted<float>(r, component(p, r.kx), component(p, r.ky), component(p, r.kz));
}

// Whether sheared vertices lie strictly on one side of the ray's line in x or in y: then no
// triangle among them contains the line (spec/qbvh16.md 8.3, "separated"). Exact comparisons
// of the sheared values, so a triangle whose closed projection holds the ray is never
// separated, and the watertight guarantee stands. Besides being cheap, the test removes the
// rounding's false hits of projections that are nearly a segment pointing at the ray.
QBVH16_HD bool all_positive(float a, float b, float c) { return a > 0.0f && b > 0.0f && c > 0.0f; }
QBVH16_HD bool all_negative(float a, float b, float c) { return a < 0.0f && b < 0.0f && c < 0.0f; }

QBVH16_HD bool separated(const ShearedVertex& a, const ShearedVertex& b, const ShearedVertex& c) {
  return all_positive(a.x, b.x, c.x) || all_negative(a.x, b.x, c.x) || all_positive(a.y, b.y, c.y) ||
         all_negative(a.y, b.y, c.y);
}

// A quad's four corners: separated implies that both its triangles are. Most quads a ray
// tests are rejected here, so the comparisons are combined without branches (& and |, not &&
// and ||): the same answer, without a mispredicted jump per comparison on the CPU.
QBVH16_HD bool separated(const ShearedVertex p[4]) {
  bool px = true, nx = true, py = true, ny = true;
  QBVH16_UNROLL
  for (int k = 0; k < 4; ++k) {
    px &= p[k].x > 0.0f;
    nx &= p[k].x < 0.0f;
    py &= p[k].y > 0.0f;
    ny &= p[k].y < 0.0f;
  }
  return px | nx | py | ny;
}

// Watertight ray/triangle test on sheared vertices. Accepts hits with tmin <= t <= tmax,
// either facing. u and v weight b and c: the hit point is (1 - u - v) a + u b + v c.
QBVH16_HD bool intersect_sheared(const RayPrecomp& r, const ShearedVertex& a, const ShearedVertex& b,
                                 const ShearedVertex& c, float tmax, TriangleHit* hit) {
  if (separated(a, b, c)) return false;
  // Edge functions.
  float u = c.x * b.y - c.y * b.x;
  float v = a.x * c.y - a.y * c.x;
  float w = b.x * a.y - b.y * a.x;
  if (u == 0.0f || v == 0.0f || w == 0.0f) {
    // On an edge at float precision: decide in double, where these products are exact.
    const double ud = double(c.x) * double(b.y) - double(c.y) * double(b.x);
    const double vd = double(a.x) * double(c.y) - double(a.y) * double(c.x);
    const double wd = double(b.x) * double(a.y) - double(b.y) * double(a.x);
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
  const float t_scaled = u * a.z + v * b.z + w * c.z;
  const float inv_det = 1.0f / det;
  const float t = t_scaled * inv_det;
  if (!(t >= r.tmin && t <= tmax)) return false;
  hit->t = t;
  hit->u = v * inv_det;
  hit->v = w * inv_det;
  return true;
}

// The same test on world-space (or frame-local) vertices p0, p1, p2.
QBVH16_HD bool intersect_triangle(const RayPrecomp& r, const float p0[3], const float p1[3],
                                  const float p2[3], float tmax, TriangleHit* hit) {
  return intersect_sheared(r, shear_vertex(r, p0), shear_vertex(r, p1), shear_vertex(r, p2), tmax, hit);
}

}  // namespace qbvh16
