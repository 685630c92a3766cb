// traverse.h - closest-hit and any-hit traversal of a qbvh16 BVH, for the CPU and CUDA runtimes.
//
// One stack-based loop serves the three layouts (paper, watertight, float) and both queries: the
// layout supplies how a sibling pair's boxes are decoded and how a leaf's triangles are
// produced, the query decides what happens on a hit. The result of a closest-hit query does not
// depend on the visiting order: a hit replaces the best one only if it is nearer, or equally
// near with a smaller id, and a box is skipped only when it starts beyond the best hit plus a
// slack (kCullSlack) larger than the rounding of the distances.
#pragma once

#include <cstdint>

#include "qbvh16/detail/decode.h"
#include "qbvh16/detail/format.h"
#include "qbvh16/detail/host_device.h"
#include "qbvh16/detail/intersect.h"
#include "qbvh16/detail/load_record.h"
#include "qbvh16/detail/scene_frame.h"
#include "qbvh16/detail/scene_view.h"
#include "qbvh16/ray.h"

#if !defined(__CUDACC__)
#include "qbvh16/detail/lanes4.h"  // the CPU decodes a paper-mode quad's corners in four lanes
#endif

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

  QBVH16_HD bool record(const RayPrecomp& r, const ShearedVertex& a, const ShearedVertex& b,
                        const ShearedVertex& c, uint32_t id) {
    TriangleHit h;
    if (!intersect_sheared(r, a, b, c, tmax, &h)) return false;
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

  // Quad q's two triangles (p0, p1, p2) and (p0, p2, p3), ids 2q and 2q + 1, from its sheared
  // corners; a lone triangle has no second. A quad whose corners are separated from the ray is
  // neither triangle's hit: the callers drop it before they come here.
  QBVH16_HD bool record_quad(const RayPrecomp& r, const ShearedVertex p[4], bool lone, uint32_t q) {
    if (record(r, p[0], p[1], p[2], 2 * q)) return true;
    return !lone && record(r, p[0], p[2], p[3], 2 * q + 1);
  }
};

// A layout supplies the sibling pairs' boxes and the leaves' primitives:
//   load_pair(scene, pair, lo, hi, info)      both children's boxes and NodeInfo words
//   LeafState open_leaf(scene, leaf)          what decoding the leaf's primitives needs
//   intersect_primitive(scene, leaf_state, i, ray, recorder)
//                                             primitive i of the open leaf; true to stop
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

  // The quad's four corners decoded (decode.h) and sheared into the ray's space (intersect.h).
  QBVH16_HD static void shear_corners(const SceneView& s, const LeafState& l, const QuadQ16& quad,
                                      const QuadQ16& high, const RayPrecomp& r, ShearedVertex p[4]) {
#if !defined(__CUDACC__)
    if constexpr (!kLattice) {
      // Paper mode on the CPU: the four corners in four lanes, each lane computing exactly what
      // the scalar code below computes for its corner (lanes4.h), so the values are the same.
      const int16_t* v = &quad.v[0][0];
      const Lanes4 scale(l.cube.scale);
      const ShearedT<Lanes4> c = shear_permuted<Lanes4>(
          r, decode_vertex_coordinate<Lanes4>(Lanes4(l.cube.centre[r.kx]), scale, Lanes4::from_i16_stride3(v + r.kx)),
          decode_vertex_coordinate<Lanes4>(Lanes4(l.cube.centre[r.ky]), scale, Lanes4::from_i16_stride3(v + r.ky)),
          decode_vertex_coordinate<Lanes4>(Lanes4(l.cube.centre[r.kz]), scale, Lanes4::from_i16_stride3(v + r.kz)));
      float x[4], y[4], z[4];
      c.x.store(x);
      c.y.store(y);
      c.z.store(z);
      for (int k = 0; k < 4; ++k) p[k] = ShearedVertex{x[k], y[k], z[k]};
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
    const QuadQ16 quad = load_record(s.quads + q);
    QuadQ16 high;  // precise leaves only
    if (kLattice && l.high != kInvalidId) high = load_record(s.quads_high + l.high + (q - l.begin));
    ShearedVertex p[4];
    shear_corners(s, l, quad, high, r, p);
    if (separated(p)) return false;  // neither triangle can be hit
    const bool lone = is_lone_triangle(quad) && (!kLattice || l.high == kInvalidId || is_lone_triangle(high));
    return rec.record_quad(r, p, lone, q);
  }
};

using QuantizedLayout = QuantizedLayoutT<false>;
using WatertightLayout = QuantizedLayoutT<true>;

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

  QBVH16_HD static LeafState open_leaf(const SceneView& s, uint32_t leaf) {
    return {s.leaf_begin[leaf], s.leaf_begin[leaf + 1]};
  }

  QBVH16_HD static bool intersect_primitive(const SceneView& s, const LeafState&, uint32_t i,
                                            const RayPrecomp& r, HitRecorder& rec) {
    const TriangleF32& tri = s.triangles[i];
    return rec.record(r, shear_vertex(r, tri.v[0]), shear_vertex(r, tri.v[1]), shear_vertex(r, tri.v[2]), i);
  }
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

// Every primitive of a leaf, in order; true as soon as the recorder says stop (any-hit). The
// binary traversal below takes the same steps one primitive at a time (step_primitive).
template <class Layout>
QBVH16_HD bool intersect_leaf(const SceneView& s, uint32_t leaf, const RayPrecomp& r, HitRecorder& rec) {
  const typename Layout::LeafState l = Layout::open_leaf(s, leaf);
  for (uint32_t p = l.begin; p < l.end; ++p)
    if (Layout::intersect_primitive(s, l, p, r, rec)) return true;
  return false;
}

// Pending subtrees of a traversal: at most kMaxTreeDepth (check_file() bounds the depth). Kept
// outside Traversal, so that a GPU holds the state's scalars in registers; only the stack,
// indexed at run time, lives in the thread's local memory.
struct StackEntry {
  uint32_t pair;
  float t_entry;
};

// The traversal of one ray, as a state that advances one step at a time: visit a pair (test
// its two boxes), or test one primitive of a leaf the pair's box test opened. trace_with runs
// it to the end; the CUDA runtime's persistent kernel interleaves it with fetching new rays, so
// that a thread whose ray has ended takes another instead of idling until its warp is done. The
// steps are the same, in the same order, either way, hence the same hits (any-hit queries
// included).
//
// Per pair, the children are visited nearest first; inner children go on the stack. The leaves
// among a pair's children are intersected before descending, nearer first, one primitive per
// step: on a GPU the threads of a warp that hit a leaf in either slot then test their
// primitives together.
template <class Layout>
struct Traversal {
  HitRecorder rec;
  RayPrecomp r;
  bool done;                       // rec.best is the answer
  uint32_t pair;                   // the pair to visit when no leaf work is pending
  typename Layout::LeafState leaf; // the open leaf; primitives [prim, leaf.end) are to test
  uint32_t prim;
  uint32_t later;                  // the pair's other leaf hit, or kInvalidId
  float later_t;
  NodeInfo inner[2];               // the pair's inner children hit, or kEmptyNode
  float inner_t[2];
  int stack_size;

  QBVH16_HD void start(const Ray& ray, bool any_hit) {
    rec = HitRecorder::start(ray, any_hit);
    done = !prepare_ray(ray, &r);
    pair = 0;
    leaf.begin = leaf.end = prim = 0;
    later = kInvalidId;
    stack_size = 0;
  }

  QBVH16_HD bool has_leaf_work() const { return prim < leaf.end; }

  // Tests the children of `pair`: opens the nearer leaf hit, keeps the inner children hit for
  // descend(), which comes at once if no leaf was hit.
  QBVH16_HD void visit_pair(const SceneView& s, StackEntry* stack) {
    float lo[2][3], hi[2][3];
    NodeInfo info[2];
    Layout::load_pair(s, pair, lo, hi, info);
    // The small arrays are indexed only by the unrolled c, so a GPU keeps them in registers.
    bool hit[2] = {false, false};
    float t_entry[2] = {0.0f, 0.0f};
    QBVH16_UNROLL
    for (int c = 0; c < 2; ++c)
      hit[c] = info[c] != kEmptyNode && intersect_box(r, lo[c], hi[c], rec.cull, &t_entry[c]);
    const bool leaf_hit[2] = {hit[0] && (info[0] & kLeafBit) != 0, hit[1] && (info[1] & kLeafBit) != 0};
    inner[0] = hit[0] && !leaf_hit[0] ? info[0] : kEmptyNode;
    inner[1] = hit[1] && !leaf_hit[1] ? info[1] : kEmptyNode;
    inner_t[0] = t_entry[0];
    inner_t[1] = t_entry[1];
    if (!leaf_hit[0] && !leaf_hit[1]) {
      descend(stack);
      return;
    }
    // The nearer leaf first (on a tie, slot 0); an any-hit query keeps slot order, the
    // reference order (spec 8.5). (Selections, not indexing by a run-time slot, keep the
    // arrays in a GPU's registers.)
    const bool both = leaf_hit[0] && leaf_hit[1];
    const bool second_first = leaf_hit[1] && (!leaf_hit[0] || (!rec.any_hit && t_entry[1] < t_entry[0]));
    leaf = Layout::open_leaf(s, (second_first ? info[1] : info[0]) & kNodeIndexMask);
    prim = leaf.begin;
    later = both ? ((second_first ? info[0] : info[1]) & kNodeIndexMask) : kInvalidId;
    later_t = second_first ? t_entry[0] : t_entry[1];
  }

  // Tests one primitive of the open leaf; after its last, the pair's other leaf, if the cull
  // distance has not moved in front of it meanwhile, or the descent.
  QBVH16_HD void step_primitive(const SceneView& s, StackEntry* stack) {
    if (Layout::intersect_primitive(s, leaf, prim, r, rec)) {  // any-hit: the answer
      prim = leaf.end;
      done = true;
      return;
    }
    if (++prim < leaf.end) return;
    if (later != kInvalidId && later_t <= rec.cull) {
      leaf = Layout::open_leaf(s, later);
      prim = leaf.begin;
      later = kInvalidId;
      return;
    }
    later = kInvalidId;
    descend(stack);
  }

  // The next pair: the nearer inner child still in front of the cull distance (a leaf just hit
  // may have moved it), the other one onto the stack; else the nearest pending subtree.
  QBVH16_HD void descend(StackEntry* stack) {
    const bool take[2] = {inner[0] != kEmptyNode && inner_t[0] <= rec.cull,
                          inner[1] != kEmptyNode && inner_t[1] <= rec.cull};
    if (take[0] && take[1]) {  // nearer first; on a tie, slot 0
      const bool second_nearer = inner_t[1] < inner_t[0];
      stack[stack_size++] = second_nearer ? StackEntry{inner[0], inner_t[0]} : StackEntry{inner[1], inner_t[1]};
      pair = second_nearer ? inner[1] : inner[0];
      return;
    }
    if (take[0] || take[1]) {
      pair = take[0] ? inner[0] : inner[1];
      return;
    }
    while (stack_size > 0) {
      const StackEntry e = stack[--stack_size];
      if (e.t_entry <= rec.cull) {
        pair = e.pair;
        return;
      }
    }
    done = true;
  }

  // One round: pairs until leaf work or the end, then that leaf work. On a GPU the threads of a
  // warp that reach a leaf wait for the others, and then all test their leaves together; the
  // CUDA runtime's persistent kernel runs rounds between taking new rays.
  QBVH16_HD void advance(const SceneView& s, StackEntry* stack) {
    while (!done && !has_leaf_work()) visit_pair(s, stack);
    while (has_leaf_work()) step_primitive(s, stack);
  }

  QBVH16_HD void run(const SceneView& s, StackEntry* stack) {
    while (!done) advance(s, stack);
  }
  static constexpr int kStackSize = int(kMaxTreeDepth);  // a pair pushes at most one entry
};

// --- Wide nodes (format 1.3) ----------------------------------------------------------------

// The index of the lowest set bit of x != 0.
QBVH16_HD int lowest_bit(uint32_t x) {
#if defined(__CUDA_ARCH__)
  return __ffs(int(x)) - 1;
#else
  return __builtin_ctz(x);
#endif
}

QBVH16_HD uint32_t popcount8(uint32_t x) {
#if defined(__CUDA_ARCH__)
  return uint32_t(__popc(x));
#else
  return uint32_t(__builtin_popcount(x));
#endif
}

// Child c's box test of a wide node, over a lane type F holding kLanes children at once: F =
// float one child at a time (the GPU, and any CPU), F = Lanes4 four at a time (the CPU with
// SSE2). Each lane computes what the float code computes for its child (decode.h, intersect.h),
// so the children entered, and where, are the same either way.
QBVH16_HD float lane_load_u8(const uint8_t* p, float) { return static_cast<float>(*p); }
QBVH16_HD uint32_t lane_bits(bool m) { return m ? 1u : 0u; }
QBVH16_HD void lane_store(float v, float* out) { *out = v; }
#if !defined(__CUDACC__)
inline Lanes4 lane_load_u8(const uint8_t* p, Lanes4) { return Lanes4::from_u8(p); }
inline uint32_t lane_bits(Mask4 m) { return uint32_t(m.bits()); }
inline void lane_store(Lanes4 v, float* out) { v.store(out); }
#endif

// The slots of node n whose boxes the ray enters before `cull` (bit c), with where it enters
// them (t_entry[c]; unset for the others).
template <class F, int kLanes>
QBVH16_HD uint32_t enter_children(const WideNodeQ8& n, const RayPrecomp& r, float cull, float t_entry[kWideNodeWidth]) {
  const F org[3] = {F(r.org[0]), F(r.org[1]), F(r.org[2])};
  const F inv_dir[3] = {F(r.inv_dir[0]), F(r.inv_dir[1]), F(r.inv_dir[2])};
  const F origin[3] = {F(n.origin[0]), F(n.origin[1]), F(n.origin[2])};
  const F scale[3] = {F(wide_scale(n.exponent[0])), F(wide_scale(n.exponent[1])), F(wide_scale(n.exponent[2]))};
  uint32_t entered = 0;
  QBVH16_UNROLL
  for (int c = 0; c < int(kWideNodeWidth); c += kLanes) {
    F lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      lo[a] = decode_box_coordinate<F>(origin[a], scale[a], lane_load_u8(&n.lo[a][c], F()));
      hi[a] = decode_box_coordinate<F>(origin[a], scale[a], lane_load_u8(&n.hi[a][c], F()));
    }
    F t;
    entered |= lane_bits(intersect_slabs<F>(org, inv_dir, F(r.tmin), lo, hi, F(cull), &t)) << c;
    lane_store(t, t_entry + c);
  }
  uint32_t occupied = n.inner_mask;
  QBVH16_UNROLL
  for (uint32_t c = 0; c < kWideNodeWidth; ++c) occupied |= n.leaf_meta[c] != 0 ? 1u << c : 0u;
  return entered & occupied;
}

QBVH16_HD uint32_t children_entered(const WideNodeQ8& n, const RayPrecomp& r, float cull, float t_entry[kWideNodeWidth]) {
#if !defined(__CUDACC__)
  return enter_children<Lanes4, 4>(n, r, cull, t_entry);
#else
  return enter_children<float, 1>(n, r, cull, t_entry);
#endif
}

// Pending wide nodes: a node pushes at most kWideNodeWidth - 1 and the tree is at most
// kMaxTreeDepth deep.
constexpr int kWideStackSize = int(kWideNodeWidth - 1) * int(kMaxTreeDepth) + 1;

// The traversal of one ray through a wide tree, one node a step (advance), with the interface
// of Traversal so that the CUDA kernel schedules either. Per node: the children entered, in
// order of entry distance (a tie: the lower slot; an any-hit query: slot order); their leaves
// intersected in that order while the cull distance has not passed them (an any-hit query stops
// at the first hit); their inner nodes pushed in the reverse order, so the first is visited next. Closest hits do not depend on
// the order (a box is skipped only when it starts beyond the best hit's cull distance).
template <class Layout>
struct WideTraversal {
  HitRecorder rec;
  RayPrecomp r;
  bool done;
  uint32_t node;  // the node to visit next
  int stack_size;

  QBVH16_HD void start(const Ray& ray, bool any_hit) {
    rec = HitRecorder::start(ray, any_hit);
    done = !prepare_ray(ray, &r);
    node = 0;
    stack_size = 0;
  }

  QBVH16_HD void advance(const SceneView& s, StackEntry* stack) {
    const WideNodeQ8 n = load_record(s.wide_nodes + node);
    float t_entry[kWideNodeWidth];
    uint32_t entered = children_entered(n, r, rec.cull, t_entry);
    // Slots entered, nearest first; an any-hit query keeps slot order (spec/qbvh16.md 8.6b), as
    // in a pair tree: any hit ends it, so the order buys little, and the sort costs.
    int order[kWideNodeWidth];
    int count = 0;
    for (uint32_t rest = entered; rest != 0; rest &= rest - 1) {
      const int c = lowest_bit(rest);
      int k = count++;
      if (!rec.any_hit)
        for (; k > 0 && t_entry[c] < t_entry[order[k - 1]]; --k) order[k] = order[k - 1];
      order[k] = c;
    }
    // Leaves, in that order.
    if (entered & ~uint32_t(n.inner_mask)) {
      const typename Layout::LeafState leaf = Layout::open_leaf(s, n.group);
      for (int k = 0; k < count; ++k) {
        const int c = order[k];
        if (((n.inner_mask >> c) & 1u) || t_entry[c] > rec.cull) continue;
        const uint32_t first = leaf.begin + (n.leaf_meta[c] & kWideLeafOffsetMask);
        const uint32_t end = first + (n.leaf_meta[c] >> kWideLeafCountShift);
        for (uint32_t q = first; q < end; ++q)
          if (Layout::intersect_primitive(s, leaf, q, r, rec)) {  // any-hit: the answer
            done = true;
            return;
          }
      }
    }
    // Inner nodes, farthest pushed first.
    for (int k = count - 1; k >= 0; --k) {
      const int c = order[k];
      if (!((n.inner_mask >> c) & 1u) || t_entry[c] > rec.cull) continue;
      const uint32_t below = n.inner_mask & ((1u << c) - 1u);
      const uint32_t child = n.child_base + popcount8(below);
      prefetch_range(s.wide_nodes + child, s.wide_nodes + child + 1);  // the CPU: fetch it now
      stack[stack_size++] = StackEntry{child, t_entry[c]};
    }
    while (stack_size > 0) {
      const StackEntry e = stack[--stack_size];
      if (e.t_entry <= rec.cull) {
        node = e.pair;
        return;
      }
    }
    done = true;
  }

  QBVH16_HD void run(const SceneView& s, StackEntry* stack) {
    while (!done) advance(s, stack);
  }
  static constexpr int kStackSize = kWideStackSize;
};

// --- Running a traversal ---------------------------------------------------------------------

// A world-space ray through traversal t (Traversal or WideTraversal): moved into the scene's
// frame when the file has one, and the answer moved back.
template <class T>
QBVH16_HD void start_world(T& t, const SceneView& s, const Ray& world_ray, bool any_hit) {
  t.start(ray_to_local(s, world_ray), any_hit);
}
template <class T>
QBVH16_HD Hit world_hit(const T& t, const SceneView& s, const Ray& world_ray) {
  return hit_to_world(s, world_ray, t.rec.best);
}

// Calls f(TraversalKind<T>{}) with the traversal T of the scene's tree and mode, and returns
// what it returns: a wide tree's, or the pair tree's of its layout (with_layout).
template <class T>
struct TraversalKind {
  using type = T;
};

#if defined(__CUDACC__)
#pragma nv_exec_check_disable
#endif
template <class F>
QBVH16_HD auto with_traversal(const SceneView& s, F&& f) {
  if (s.wide_nodes) return f(TraversalKind<WideTraversal<WatertightLayout>>{});
  if (!s.quantized) return f(TraversalKind<Traversal<FloatLayout>>{});
  if (s.watertight) return f(TraversalKind<Traversal<WatertightLayout>>{});
  return f(TraversalKind<Traversal<QuantizedLayout>>{});
}

// A ray in the scene's local space through traversal T.
template <class T>
QBVH16_HD Hit trace_with(const SceneView& s, const Ray& ray, bool any_hit) {
  StackEntry stack[T::kStackSize];
  T t;
  t.start(ray, any_hit);
  t.run(s, stack);
  return t.rec.best;
}

// A world-space ray through traversal T, moved into the frame and back when the file has one.
template <class T>
QBVH16_HD Hit trace_world(const SceneView& s, const Ray& ray, bool any_hit) {
  StackEntry stack[T::kStackSize];
  T t;
  start_world(t, s, ray, any_hit);
  t.run(s, stack);
  return world_hit(t, s, ray);
}

// Closest hit or first hit of a ray already in the scene's local space.
QBVH16_HD Hit trace_local(const SceneView& s, const Ray& ray, bool any_hit) {
  return with_traversal(s, [&](auto kind) { return trace_with<typename decltype(kind)::type>(s, ray, any_hit); });
}

// Closest hit (any_hit = false) or the first hit found in this traversal order (any_hit = true)
// of a world-space ray.
QBVH16_HD Hit trace(const SceneView& s, const Ray& ray, bool any_hit) {
  return with_traversal(s, [&](auto kind) { return trace_world<typename decltype(kind)::type>(s, ray, any_hit); });
}

}  // namespace qbvh16
