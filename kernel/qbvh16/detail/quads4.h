// quads4.h - the CPU's test of a run of quantized quads, four quads at a time (one per SSE2
// lane; lanes4.h).
//
// Lane j holds quad j of the four: its corners decoded, sheared into the ray's space, the
// separation test, and each triangle's edge functions, determinant and distance, each step the
// IEEE operation the scalar code (intersect.h, intersect_sheared) does, in the same order. A
// triangle on an edge at float precision (an edge function exactly zero) takes the scalar test
// itself, with its double-precision decision. The hits are then offered to the recorder one by
// one in primitive order (quad by quad, a quad's first triangle first), each checked against
// the best distance found so far, as the scalar loop would have. So the closest hit, and an
// any-hit query's first hit, are the scalar code's to the bit; only the speed differs.
#pragma once

#include <cstdint>

#include "qbvh16/detail/decode.h"
#include "qbvh16/detail/format.h"
#include "qbvh16/detail/hit_recorder.h"
#include "qbvh16/detail/intersect.h"
#include "qbvh16/detail/lanes4.h"

namespace qbvh16 {

// One triangle of each of four quads, (a, b, c) in lanes: which lanes hit it in float (hit, with
// t, u, v), and which need the scalar test (on_edge: an edge function is exactly zero).
struct TriangleLanes {
  Lanes4 t, u, v;
  int hit, on_edge;  // lane j -> bit j
};

// Lanes where all of the values are > 0 (positive) or < 0 (negative), or any of them is.
template <class... L>
Mask4 all_positive4(Lanes4 a, L... rest) { return ((a > Lanes4(0.0f)) & ... & (rest > Lanes4(0.0f))); }
template <class... L>
Mask4 all_negative4(Lanes4 a, L... rest) { return ((a < Lanes4(0.0f)) & ... & (rest < Lanes4(0.0f))); }
template <class... L>
Mask4 any_positive4(Lanes4 a, L... rest) { return ((a > Lanes4(0.0f)) | ... | (rest > Lanes4(0.0f))); }
template <class... L>
Mask4 any_negative4(Lanes4 a, L... rest) { return ((a < Lanes4(0.0f)) | ... | (rest < Lanes4(0.0f))); }
template <class... L>
Mask4 any_zero4(Lanes4 a, L... rest) { return ((a == Lanes4(0.0f)) | ... | (rest == Lanes4(0.0f))); }

inline TriangleLanes intersect_sheared4(const RayPrecomp& r, const ShearedT<Lanes4>& a, const ShearedT<Lanes4>& b,
                                        const ShearedT<Lanes4>& c, float tmax) {
  const Mask4 separated = all_positive4(a.x, b.x, c.x) | all_negative4(a.x, b.x, c.x) |
                          all_positive4(a.y, b.y, c.y) | all_negative4(a.y, b.y, c.y);
  const Lanes4 u = c.x * b.y - c.y * b.x;
  const Lanes4 v = a.x * c.y - a.y * c.x;
  const Lanes4 w = b.x * a.y - b.y * a.x;
  const Mask4 on_edge = any_zero4(u, v, w);
  const Mask4 mixed = any_negative4(u, v, w) & any_positive4(u, v, w);
  const Lanes4 det = u + v + w;
  const Lanes4 t_scaled = u * a.z + v * b.z + w * c.z;
  const Lanes4 inv_det = Lanes4(1.0f) / det;
  const Lanes4 t = t_scaled * inv_det;
  const Mask4 in_range = (t >= Lanes4(r.tmin)) & (t <= Lanes4(tmax));
  const int outside = separated.bits();
  TriangleLanes out;
  out.t = t;
  out.u = v * inv_det;
  out.v = w * inv_det;
  out.on_edge = on_edge.bits() & ~outside;
  out.hit = in_range.bits() & ~(outside | on_edge.bits() | mixed.bits() | any_zero4(det).bits());
  return out;
}

// Lane j of four sheared corners, as a scalar vertex.
inline ShearedVertex lane_vertex(const float x[4], const float y[4], const float z[4], int j) {
  return ShearedVertex{x[j], y[j], z[j]};
}

// Quads [first, end) of `quads`, whose corner k's coordinate on axis `axis` for four quads is
// coordinate(quad_ptrs, k, axis) (a Lanes4: the leaf's decode). true to stop (any-hit).
template <class Coordinate>
bool intersect_quads4(const QuadQ16* quads, uint32_t first, uint32_t end, const Coordinate& coordinate,
                      const RayPrecomp& r, HitRecorder& rec) {
  for (uint32_t q = first; q < end; q += 4) {
    const uint32_t count = end - q < 4 ? end - q : 4;
    // A short run repeats its last quad in the spare lanes, which are then ignored.
    const QuadQ16* quad[4];
    for (uint32_t j = 0; j < 4; ++j) quad[j] = quads + q + (j < count ? j : count - 1);
    ShearedT<Lanes4> p[4];
    for (int k = 0; k < 4; ++k)
      p[k] = shear_permuted<Lanes4>(r, coordinate(quad, k, r.kx), coordinate(quad, k, r.ky), coordinate(quad, k, r.kz));
    // The quad's separation test (intersect.h, separated of four corners).
    const Mask4 separated =
        all_positive4(p[0].x, p[1].x, p[2].x, p[3].x) | all_negative4(p[0].x, p[1].x, p[2].x, p[3].x) |
        all_positive4(p[0].y, p[1].y, p[2].y, p[3].y) | all_negative4(p[0].y, p[1].y, p[2].y, p[3].y);
    const int live = ~separated.bits() & ((1 << count) - 1);
    if (live == 0) continue;
    // Both triangles against the present tmax; a hit is re-checked against the tmax it finds
    // when it is offered, which earlier lanes may have lowered.
    const TriangleLanes tri[2] = {intersect_sheared4(r, p[0], p[1], p[2], rec.tmax),
                                  intersect_sheared4(r, p[0], p[2], p[3], rec.tmax)};
    if (((tri[0].hit | tri[0].on_edge | tri[1].hit | tri[1].on_edge) & live) == 0) continue;
    float t[2][4], u[2][4], v[2][4], x[4][4], y[4][4], zs[4][4];
    for (int i = 0; i < 2; ++i) {
      tri[i].t.store(t[i]);
      tri[i].u.store(u[i]);
      tri[i].v.store(v[i]);
    }
    if (((tri[0].on_edge | tri[1].on_edge) & live) != 0)
      for (int k = 0; k < 4; ++k) {
        p[k].x.store(x[k]);
        p[k].y.store(y[k]);
        p[k].z.store(zs[k]);
      }
    static constexpr int kCorners[2][3] = {{0, 1, 2}, {0, 2, 3}};
    for (int j = 0; j < int(count); ++j) {
      if (((live >> j) & 1) == 0) continue;
      const int triangles = is_lone_triangle(*quad[j]) ? 1 : 2;
      for (int i = 0; i < triangles; ++i) {
        const uint32_t id = 2 * (q + uint32_t(j)) + uint32_t(i);
        TriangleHit h;
        if ((tri[i].on_edge >> j) & 1) {
          const int* c = kCorners[i];
          if (!intersect_sheared(r, lane_vertex(x[c[0]], y[c[0]], zs[c[0]], j), lane_vertex(x[c[1]], y[c[1]], zs[c[1]], j),
                                 lane_vertex(x[c[2]], y[c[2]], zs[c[2]], j), rec.tmax, &h))
            continue;
        } else if (((tri[i].hit >> j) & 1) && t[i][j] <= rec.tmax) {
          h = TriangleHit{t[i][j], u[i][j], v[i][j]};
        } else {
          continue;
        }
        if (rec.offer(h, id)) return true;
      }
    }
  }
  return false;
}

}  // namespace qbvh16
