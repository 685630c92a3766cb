// quad_lanes.h - the CPU's test of several quantized quads at once, one quad per lane: four
// with SSE2 (Lanes4, lanes4.h), eight with AVX2 (Lanes8, lanes8.h).
//
// Lane j holds quad j of the batch: its corners decoded, sheared into the ray's space, the
// separation test, and each triangle's edge functions, determinant and distance, each step the
// IEEE operation the scalar code (intersect.h, intersect_sheared) does, in the same order. A
// triangle on an edge at float precision (an edge function exactly zero) takes the scalar test
// itself, with its double-precision decision. The hits are then offered to the recorder one by
// one in lane order (quad by quad, a quad's first triangle first), each checked against the
// best distance found so far, as the scalar loop over the same quads would have. So the closest
// hit, and an any-hit query's first hit, are the scalar code's to the bit; only the speed
// differs.
#pragma once

#include <cstdint>

#include "qbvh16/detail/decode.h"
#include "qbvh16/detail/format.h"
#include "qbvh16/detail/hit_recorder.h"
#include "qbvh16/detail/intersect.h"
#include "qbvh16/detail/lanes4.h"
#include "qbvh16/detail/lanes8.h"

namespace qbvh16 {

// The lane type of a batch of quads: eight where the compiler targets AVX2, else four.
#if defined(__AVX2__)
using QuadLanes = Lanes8;
#else
using QuadLanes = Lanes4;
#endif
constexpr int kQuadLanes = QuadLanes::kLanes;

template <class L>
using MaskOf = decltype(L(0.0f) > L(0.0f));

// Lanes where all of the values are > 0 (positive) or < 0 (negative), or any of them is.
template <class L, class... R>
MaskOf<L> all_positive_lanes(L a, R... rest) { return ((a > L(0.0f)) & ... & (rest > L(0.0f))); }
template <class L, class... R>
MaskOf<L> all_negative_lanes(L a, R... rest) { return ((a < L(0.0f)) & ... & (rest < L(0.0f))); }
template <class L, class... R>
MaskOf<L> any_positive_lanes(L a, R... rest) { return ((a > L(0.0f)) | ... | (rest > L(0.0f))); }
template <class L, class... R>
MaskOf<L> any_negative_lanes(L a, R... rest) { return ((a < L(0.0f)) | ... | (rest < L(0.0f))); }
template <class L, class... R>
MaskOf<L> any_zero_lanes(L a, R... rest) { return ((a == L(0.0f)) | ... | (rest == L(0.0f))); }

// One triangle of each quad of a batch, (a, b, c) in lanes: which lanes hit it in float (hit,
// with t, u, v), and which need the scalar test (on_edge: an edge function is exactly zero).
template <class L>
struct TriangleLanes {
  L t, u, v;
  int hit, on_edge;  // lane j -> bit j
};

template <class L>
TriangleLanes<L> intersect_sheared_lanes(const RayPrecomp& r, const ShearedT<L>& a, const ShearedT<L>& b,
                                         const ShearedT<L>& c, float tmax) {
  const auto separated = all_positive_lanes(a.x, b.x, c.x) | all_negative_lanes(a.x, b.x, c.x) |
                         all_positive_lanes(a.y, b.y, c.y) | all_negative_lanes(a.y, b.y, c.y);
  const L u = c.x * b.y - c.y * b.x;
  const L v = a.x * c.y - a.y * c.x;
  const L w = b.x * a.y - b.y * a.x;
  const auto on_edge = any_zero_lanes(u, v, w);
  const auto mixed = any_negative_lanes(u, v, w) & any_positive_lanes(u, v, w);
  const L det = u + v + w;
  const L t_scaled = u * a.z + v * b.z + w * c.z;
  const L inv_det = L(1.0f) / det;
  const L t = t_scaled * inv_det;
  const auto in_range = (t >= L(r.tmin)) & (t <= L(tmax));
  const int outside = separated.bits();
  TriangleLanes<L> out;
  out.t = t;
  out.u = v * inv_det;
  out.v = w * inv_det;
  out.on_edge = on_edge.bits() & ~outside;
  out.hit = in_range.bits() & ~(outside | on_edge.bits() | mixed.bits() | any_zero_lanes(det).bits());
  return out;
}

// Quads index[0], ..., index[count - 1] (count <= L::kLanes), in that order, one per lane, from
// their corners p[k] sheared into the ray's space (lane j: quad j's corner k); lone(j) tells
// whether quad j is a lone triangle. true to stop (any hit).
template <class L, class Lone>
bool intersect_sheared_quads(ShearedT<L> p[4], const uint32_t* index, int count, const Lone& lone,
                             const RayPrecomp& r, HitRecorder& rec) {
  constexpr int kLanes = L::kLanes;
  // The quad's separation test (intersect.h, separated of four corners).
  const auto separated =
      all_positive_lanes(p[0].x, p[1].x, p[2].x, p[3].x) | all_negative_lanes(p[0].x, p[1].x, p[2].x, p[3].x) |
      all_positive_lanes(p[0].y, p[1].y, p[2].y, p[3].y) | all_negative_lanes(p[0].y, p[1].y, p[2].y, p[3].y);
  const int live = ~separated.bits() & ((1 << count) - 1);
  if (live == 0) return false;
  // Both triangles against the present tmax; a hit is re-checked against the tmax it finds
  // when it is offered, which earlier lanes may have lowered.
  const TriangleLanes<L> tri[2] = {intersect_sheared_lanes(r, p[0], p[1], p[2], rec.tmax),
                                   intersect_sheared_lanes(r, p[0], p[2], p[3], rec.tmax)};
  if (((tri[0].hit | tri[0].on_edge | tri[1].hit | tri[1].on_edge) & live) == 0) return false;
  float t[2][kLanes], u[2][kLanes], v[2][kLanes], x[4][kLanes], y[4][kLanes], zs[4][kLanes];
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
  for (int j = 0; j < count; ++j) {
    if (((live >> j) & 1) == 0) continue;
    const int triangles = lone(j) ? 1 : 2;
    for (int i = 0; i < triangles; ++i) {
      const uint32_t id = 2 * index[j] + uint32_t(i);
      TriangleHit h;
      if ((tri[i].on_edge >> j) & 1) {
        const int* c = kCorners[i];
        auto corner = [&](int k) { return ShearedVertex{x[k][j], y[k][j], zs[k][j]}; };
        if (!intersect_sheared(r, corner(c[0]), corner(c[1]), corner(c[2]), rec.tmax, &h)) continue;
      } else if (((tri[i].hit >> j) & 1) && t[i][j] <= rec.tmax) {
        h = TriangleHit{t[i][j], u[i][j], v[i][j]};
      } else {
        continue;
      }
      if (rec.offer(h, id)) return true;
    }
  }
  return false;
}

// Quads index[0], ..., index[count - 1] (count <= L::kLanes) of `quads`, in that order, one per
// lane. corners(columns, k, a) is corner k's coordinate a of every lane (an L: the leaf's
// decode of the columns, lanes4.h's I16Columns4 or lanes8.h's I16Columns8). true to stop (any
// hit).
template <class L, class Corners>
bool intersect_quad_lanes(const QuadQ16* quads, const uint32_t* index, int count, const Corners& corners,
                          const RayPrecomp& r, HitRecorder& rec) {
  constexpr int kLanes = L::kLanes;
  // Spare lanes repeat the last quad, and are then ignored.
  const QuadQ16* quad[kLanes];
  const int16_t* row[kLanes];
  for (int j = 0; j < kLanes; ++j) {
    quad[j] = quads + index[j < count ? j : count - 1];
    row[j] = &quad[j]->v[0][0];
  }
  const auto columns = load_columns(row, L());
  ShearedT<L> p[4];
  for (int k = 0; k < 4; ++k)
    p[k] = shear_permuted<L>(r, corners(columns, k, r.kx), corners(columns, k, r.ky), corners(columns, k, r.kz));
  return intersect_sheared_quads<L>(p, index, count, [&](int j) { return is_lone_triangle(*quad[j]); }, r, rec);
}

// Quads [first, end) of `quads`, kLanes at a time, as intersect_quad_lanes.
template <class L, class Corners>
bool intersect_quad_run(const QuadQ16* quads, uint32_t first, uint32_t end, const Corners& corners,
                        const RayPrecomp& r, HitRecorder& rec) {
  constexpr int kLanes = L::kLanes;
  for (uint32_t q = first; q < end; q += kLanes) {
    const int count = end - q < uint32_t(kLanes) ? int(end - q) : kLanes;
    uint32_t index[kLanes];
    for (int j = 0; j < kLanes; ++j) index[j] = q + uint32_t(j);
    if (intersect_quad_lanes<L>(quads, index, count, corners, r, rec)) return true;
  }
  return false;
}

}  // namespace qbvh16
