// layouts.h - how each mode's tree boxes and leaves are read, for both runtimes' traversals.
//
// A layout (paper, watertight, float) supplies how a sibling pair's boxes are decoded and how a
// leaf's primitives are decoded and intersected; the HitRecorder decides what a hit does (keep
// the nearest, or stop at the first). with_layout is the one place a mode chooses its code.
#pragma once

#include <cstdint>

#include "qbvh16/detail/decode.h"
#include "qbvh16/detail/format.h"
#include "qbvh16/detail/hit_recorder.h"
#include "qbvh16/detail/host_device.h"
#include "qbvh16/detail/intersect.h"
#include "qbvh16/detail/load_record.h"
#include "qbvh16/detail/scene_view.h"
#include "qbvh16/ray.h"

#if !defined(__CUDACC__)
#include "qbvh16/detail/lanes4.h"      // the CPU decodes a quad's corners in four lanes
#include "qbvh16/detail/quad_lanes.h"  // and tests a leaf's quads four or eight at a time
#include "qbvh16/detail/cluster_lanes8.h"  // with AVX2, eight quads of a cluster decoded at once
#endif

namespace qbvh16 {

// A layout supplies the sibling pairs' boxes and the leaves' primitives:
//   load_pair(scene, pair, lo, hi, info)      both children's boxes and NodeInfo words
//   LeafState open_leaf(scene, leaf)          what decoding the leaf's primitives needs
//   intersect_primitive(scene, leaf_state, i, ray, recorder)
//                                             primitive i of the open leaf; true to stop
//   intersect_primitives(scene, leaf_state, first, end, ray, recorder)
//                                             primitives [first, end) of it, in that order
//   intersect_primitive_list(scene, leaf_state, index, count, ray, recorder)
//                                             the CPU: primitives index[0..count) of it, in that
//                                             order, count <= kQuadLanes (one step of lanes)
// Records are read with load_record, so a GPU fetches them as whole words.

// Quantized boxes on the global grid; quads decoded per leaf cube (kLattice = false, paper
// mode) or on the global vertex lattice (kLattice = true, watertight mode).
template <bool kLattice>
struct QuantizedLayoutT {
  QBVH16_HD static void load_pair(const SceneView& s, uint32_t pair, float lo[2][3],
                                  float hi[2][3], NodeInfo info[2]) {
    const NodePairQ16 p = load_record(s.pairs_q16 + pair);
    for (int c = 0; c < 2; ++c) {
      decode_box(p.box[c], s.grid_origin, s.grid_step, lo[c], hi[c]);
      info[c] = p.info[c];
    }
  }

  struct LeafState {
    uint32_t begin, end;          // the leaf's primitives
    LeafDecodeQ16 cube;           // paper mode
    LeafDecodeLattice on_lattice; // watertight mode
    uint32_t high;                // watertight mode: where the high halves start, or kInvalidId
  };

  // Asks for what open_leaf reads first, while the node's boxes are tested (the CPU).
  QBVH16_HD static void prefetch_leaf(const SceneView& s, uint32_t leaf) {
    prefetch(s.leaf_begin + leaf);
    prefetch(kLattice ? static_cast<const void*>(s.leaf_lattice + leaf) : static_cast<const void*>(s.leaf_decode + leaf));
  }

  QBVH16_HD static LeafState open_leaf(const SceneView& s, uint32_t leaf) {
    LeafState l;
    l.begin = s.leaf_begin[leaf];
    l.end = s.leaf_begin[leaf + 1];
    l.high = kInvalidId;
    if (kLattice) {
      l.on_lattice = load_record(s.leaf_lattice + leaf);
      l.high = high_begin(s, leaf);
    } else {
      l.cube = load_record(s.leaf_decode + leaf);
    }
    prefetch_range(s.quads + l.begin, s.quads + l.end);
    return l;
  }

#if !defined(__CUDACC__)
  static void store_sheared(const ShearedT<Lanes4>& c, ShearedVertex p[4]) {
    float x[4], y[4], z[4];
    c.x.store(x);
    c.y.store(y);
    c.z.store(z);
    for (int k = 0; k < 4; ++k) p[k] = ShearedVertex{x[k], y[k], z[k]};
  }
#endif

  // The quad's four corners decoded (decode.h) and sheared into the ray's space (intersect.h).
  QBVH16_HD static void shear_corners(const SceneView& s, const LeafState& l, const QuadQ16& quad,
                                      const QuadQ16& high, const RayPrecomp& r, ShearedVertex p[4]) {
#if !defined(__CUDACC__)
    // The CPU: the four corners in four lanes, each lane computing exactly what the scalar code
    // below computes for its corner (lanes4.h), so the values are the same.
    auto corners = [&](int a, const int16_t* p[4]) {  // coordinate a of the four corners
      for (int k = 0; k < 4; ++k) p[k] = &quad.v[k][a];
      return p;
    };
    const int16_t* at[4];
    if constexpr (!kLattice) {
      const Lanes4 scale(l.cube.scale);
      auto coordinate = [&](int a) {
        return decode_vertex_coordinate<Lanes4>(Lanes4(l.cube.centre[a]), scale, Lanes4::from_i16(corners(a, at)));
      };
      store_sheared(shear_permuted<Lanes4>(r, coordinate(r.kx), coordinate(r.ky), coordinate(r.kz)), p);
      return;
    } else if (l.high == kInvalidId) {  // 16-bit offsets (a precise leaf takes the scalar path)
      const Lanes4 step(s.lattice->step);
      auto coordinate = [&](int a) {
        return decode_lattice_value<Lanes4>(
            Lanes4(s.lattice->origin[a]), step,
            Lanes4::from_lattice_i16(corners(a, at), l.on_lattice.base[a], l.on_lattice.shift));
      };
      store_sheared(shear_permuted<Lanes4>(r, coordinate(r.kx), coordinate(r.ky), coordinate(r.kz)), p);
      return;
    }
#endif
    float corner[4][3];
    QBVH16_UNROLL
    for (int k = 0; k < 4; ++k) {
      if (!kLattice)
        decode_vertex(l.cube, quad.v[k], corner[k]);
      else if (l.high == kInvalidId)
        decode_lattice_vertex(*s.lattice, l.on_lattice, quad.v[k], corner[k]);
      else
        decode_precise_lattice_vertex(*s.lattice, l.on_lattice, quad.v[k], high.v[k], corner[k]);
    }
    // Each corner sheared once for both triangles.
    QBVH16_UNROLL
    for (int k = 0; k < 4; ++k) p[k] = shear_vertex(r, corner[k]);
  }

  QBVH16_HD static bool intersect_primitive(const SceneView& s, const LeafState& l, uint32_t q,
                                            const RayPrecomp& r, HitRecorder& rec) {
    const auto& quad = load_record(s.quads + q);
    // A precise leaf's high halves; other leaves never read them (the quad stands in).
    const bool precise = kLattice && l.high != kInvalidId;
    const auto& high = precise ? load_record(s.quads_high + l.high + (q - l.begin)) : quad;
    ShearedVertex p[4];
    shear_corners(s, l, quad, high, r, p);
    if (separated(p)) return false;  // neither triangle can be hit
    const bool lone = is_lone_triangle(quad) && (!precise || is_lone_triangle(high));
    return rec.record_quad(r, p, lone, q);
  }

#if !defined(__CUDACC__)
  // The CPU: corner k's coordinate a of a batch of quads (quad_lanes.h), in lanes of type L,
  // each lane decoded as decode.h decodes one coordinate (16-bit offsets only: a precise leaf
  // takes the scalar path).
  template <class L>
  struct LaneCorners {
    const SceneView& s;
    const LeafState& l;
    template <class Columns>
    L operator()(const Columns& columns, int k, int a) const {
      if constexpr (!kLattice)
        return decode_vertex_coordinate<L>(L(l.cube.centre[a]), L(l.cube.scale), columns.as_float(3 * k + a));
      else
        return decode_lattice_value<L>(L(s.lattice->origin[a]), L(s.lattice->step),
                                       columns.on_lattice(3 * k + a, l.on_lattice.base[a], l.on_lattice.shift));
    }
  };

  static bool intersect_primitive_list(const SceneView& s, const LeafState& l, const uint32_t* index, int count,
                                       const RayPrecomp& r, HitRecorder& rec) {
    if (l.high == kInvalidId) return intersect_quad_lanes<QuadLanes>(s.quads, index, count, LaneCorners<QuadLanes>{s, l}, r, rec);
    for (int j = 0; j < count; ++j)
      if (intersect_primitive(s, l, index[j], r, rec)) return true;
    return false;
  }
#endif

  QBVH16_HD static bool intersect_primitives(const SceneView& s, const LeafState& l, uint32_t first, uint32_t end,
                                             const RayPrecomp& r, HitRecorder& rec) {
#if !defined(__CUDACC__)
    // The CPU: kQuadLanes quads at a time (quad_lanes.h), each lane computing what
    // intersect_primitive computes for its quad. l.high is kInvalidId in paper mode too.
    if (l.high == kInvalidId) return intersect_quad_run<QuadLanes>(s.quads, first, end, LaneCorners<QuadLanes>{s, l}, r, rec);
#endif
    for (uint32_t q = first; q < end; ++q)
      if (intersect_primitive(s, l, q, r, rec)) return true;
    return false;
  }
};

using QuantizedLayout = QuantizedLayoutT<false>;
using WatertightLayout = QuantizedLayoutT<true>;

// Clustered leaves (format 1.4, with wide nodes only): a quad's corners are four indices into
// its cluster's bit-packed lattice points (decode.h), decoded as every watertight vertex is, so
// the corners, and so the hits, are those of the same scene with quad leaves.
struct ClusterLayout {
  struct LeafState {
    uint32_t begin, end;     // the leaf's primitives
    ClusterDecode cluster;
  };

  // Asks for what open_leaf reads first, while the node's boxes are tested (the CPU).
  QBVH16_HD static void prefetch_leaf(const SceneView& s, uint32_t leaf) {
    prefetch(s.leaf_begin + leaf);
    prefetch(s.cluster_headers + leaf);
  }

  QBVH16_HD static LeafState open_leaf(const SceneView& s, uint32_t leaf) {
    LeafState l;
    l.begin = s.leaf_begin[leaf];
    l.end = s.leaf_begin[leaf + 1];
    l.cluster = cluster_decode(load_record(s.cluster_headers + leaf), s.cluster_data, l.end - l.begin);
    // Its indices and about as many vertices as a closed mesh's quads name (two new ones a quad).
    prefetch_range(l.cluster.indices, l.cluster.vertices + (2 * (l.end - l.begin) + 2) * l.cluster.stride / 32 + 2);
    return l;
  }

  // The lattice points of quad q's corners, and whether it is a lone triangle.
  QBVH16_HD static bool corner_points(const LeafState& l, uint32_t q, int32_t n[4][3]) {
    uint32_t index[4];
    cluster_corner_indices(l.cluster, q - l.begin, index);
    QBVH16_UNROLL
    for (uint32_t k = 0; k < 4; ++k) cluster_lattice_point(l.cluster, index[k], n[k]);
    return index[3] == index[2];
  }

  QBVH16_HD static bool intersect_primitive(const SceneView& s, const LeafState& l, uint32_t q,
                                            const RayPrecomp& r, HitRecorder& rec) {
    int32_t n[4][3];
    const bool lone = corner_points(l, q, n);
    ShearedVertex p[4];
    QBVH16_UNROLL
    for (int k = 0; k < 4; ++k) {
      float corner[3];
      for (int a = 0; a < 3; ++a)
        corner[a] = decode_lattice_value<float>(s.lattice->origin[a], s.lattice->step, static_cast<float>(n[k][a]));
      p[k] = shear_vertex(r, corner);
    }
    if (separated(p)) return false;  // neither triangle can be hit
    return rec.record_quad(r, p, lone, q);
  }

  QBVH16_HD static bool intersect_primitives(const SceneView& s, const LeafState& l, uint32_t first, uint32_t end,
                                             const RayPrecomp& r, HitRecorder& rec) {
    for (uint32_t q = first; q < end; ++q)
      if (intersect_primitive(s, l, q, r, rec)) return true;
    return false;
  }

#if !defined(__CUDACC__)
  // The CPU: the batch's corners gathered as lattice points, one quad per lane, then decoded
  // and sheared in lanes, each lane's arithmetic that of intersect_primitive for its quad.
  static bool intersect_primitive_list(const SceneView& s, const LeafState& l, const uint32_t* index, int count,
                                       const RayPrecomp& r, HitRecorder& rec) {
    using L = QuadLanes;
    constexpr int kLanes = L::kLanes;
#if defined(__AVX2__)
    if (l.cluster.stride <= 57) {  // each vertex from one window, as cluster_lattice_point reads it
      uint32_t local[kLanes];
      for (int j = 0; j < kLanes; ++j) local[j] = index[j < count ? j : count - 1] - l.begin;
      const ClusterCorners8 corners = cluster_corners8(l.cluster, local, count);
      return intersect_lattice_lanes(s, [&](int k, int a) { return L(_mm256_cvtepi32_ps(corners.n[k][a])); },
                                     corners.lone, index, count, r, rec);
    }
#endif
    alignas(32) int32_t column[4][3][kLanes];
    uint32_t lone = 0;
    for (int j = 0; j < kLanes; ++j) {  // spare lanes repeat the last quad, and are then ignored
      int32_t n[4][3];
      lone |= uint32_t(corner_points(l, index[j < count ? j : count - 1], n)) << j;
      for (int k = 0; k < 4; ++k)
        for (int a = 0; a < 3; ++a) column[k][a][j] = n[k][a];
    }
    return intersect_lattice_lanes(s, [&](int k, int a) { return L::from_i32(column[k][a]); }, lone, index, count, r,
                                   rec);
  }

 private:
  // The quads whose corners' lattice points lanes(k, a) gives (corner k, axis a, as floats, one
  // quad a lane; bit j of lone: quad j is a lone triangle), decoded and sheared in lanes.
  template <class Lattice>
  static bool intersect_lattice_lanes(const SceneView& s, const Lattice& lanes, uint32_t lone, const uint32_t* index,
                                      int count, const RayPrecomp& r, HitRecorder& rec) {
    using L = QuadLanes;
    auto coordinate = [&](int k, int a) {
      return decode_lattice_value<L>(L(s.lattice->origin[a]), L(s.lattice->step), lanes(k, a));
    };
    ShearedT<L> p[4];
    for (int k = 0; k < 4; ++k) p[k] = shear_permuted<L>(r, coordinate(k, r.kx), coordinate(k, r.ky), coordinate(k, r.kz));
    return intersect_sheared_quads<L>(p, index, count, [&](int j) { return ((lone >> j) & 1u) != 0; }, r, rec);
  }
#endif
};

struct FloatLayout {
  QBVH16_HD static void load_pair(const SceneView& s, uint32_t pair, float lo[2][3],
                                  float hi[2][3], NodeInfo info[2]) {
    const NodePairF32 p = load_record(s.pairs_f32 + pair);
    for (int c = 0; c < 2; ++c) {
      for (int a = 0; a < 3; ++a) {
        lo[c][a] = p.box[c].lo[a];
        hi[c][a] = p.box[c].hi[a];
      }
      info[c] = p.info[c];
    }
  }

  struct LeafState {
    uint32_t begin, end;
  };

  QBVH16_HD static void prefetch_leaf(const SceneView& s, uint32_t leaf) { prefetch(s.leaf_begin + leaf); }

  QBVH16_HD static LeafState open_leaf(const SceneView& s, uint32_t leaf) {
    return {s.leaf_begin[leaf], s.leaf_begin[leaf + 1]};
  }

  QBVH16_HD static bool intersect_primitive(const SceneView& s, const LeafState&, uint32_t i,
                                            const RayPrecomp& r, HitRecorder& rec) {
    const TriangleF32& tri = s.triangles[i];
    return rec.record(r, shear_vertex(r, tri.v[0]), shear_vertex(r, tri.v[1]), shear_vertex(r, tri.v[2]), i);
  }

  QBVH16_HD static bool intersect_primitives(const SceneView& s, const LeafState& l, uint32_t first, uint32_t end,
                                             const RayPrecomp& r, HitRecorder& rec) {
    for (uint32_t i = first; i < end; ++i)
      if (intersect_primitive(s, l, i, r, rec)) return true;
    return false;
  }

#if !defined(__CUDACC__)
  static bool intersect_primitive_list(const SceneView& s, const LeafState& l, const uint32_t* index, int count,
                                       const RayPrecomp& r, HitRecorder& rec) {
    for (int j = 0; j < count; ++j)
      if (intersect_primitive(s, l, index[j], r, rec)) return true;
    return false;
  }
#endif
};

// Calls f(Layout{}) with the layout of the scene's mode, and returns what it returns: the one
// place where a mode chooses its code (both runtimes, any traversal).
#if defined(__CUDACC__)
// Host code passes host-only functions too (the CUDA runtime's kernel launch): an instantiation
// runs where its f runs, which is what nvcc's execution-space check cannot see for a template.
#pragma nv_exec_check_disable
#endif
template <class F>
QBVH16_HD auto with_layout(const SceneView& s, F&& f) {
  if (!s.quantized) return f(FloatLayout{});
  if (s.watertight) return f(WatertightLayout{});
  return f(QuantizedLayout{});
}

// A pending subtree of a traversal: a pair (Traversal) or a wide node (WideTraversal) and where
// the ray enters its box. The stack is kept outside the traversal state, so that a GPU holds
// the state's scalars in registers; only the stack, indexed at run time, lives in the thread's
// local memory. Each traversal says how deep it can grow (kStackSize).
struct StackEntry {
  uint32_t node;
  float t_entry;
};

// Pops entries until one the ray may still reach (entered no farther than cull) and stores its
// node; false when the stack runs out, which ends the traversal.
QBVH16_HD bool pop_reachable(StackEntry* stack, int& stack_size, float cull, uint32_t* node) {
  while (stack_size > 0) {
    const StackEntry e = stack[--stack_size];
    if (e.t_entry <= cull) {
      *node = e.node;
      return true;
    }
  }
  return false;
}

}  // namespace qbvh16
