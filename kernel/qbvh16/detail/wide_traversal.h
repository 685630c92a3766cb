// wide_traversal.h - the traversal of wide nodes (format 1.3, spec/qbvh16.md 8.6b), closest
// and any hit, for the CPU (a node's children in SSE2 or AVX2 lanes) and CUDA (one by one).
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "qbvh16/detail/layouts.h"
#if !defined(__CUDACC__)
#include "qbvh16/detail/lanes8.h"  // where the compiler targets AVX2: eight children at once
#endif

namespace qbvh16 {

// The index of the lowest set bit of x != 0, and the zero bits above the highest.
QBVH16_HD int lowest_bit(uint32_t x) {
#if defined(__CUDA_ARCH__)
  return __ffs(int(x)) - 1;
#else
  return __builtin_ctz(x);
#endif
}
QBVH16_HD int highest_zeros(uint32_t x) {
#if defined(__CUDA_ARCH__)
  return __clz(int(x));
#else
  return __builtin_clz(x);
#endif
}

// A wide node's slab test, for the children of lane type F at once: F = float one child at a
// time (the GPU), Lanes4 four (the CPU with SSE2), Lanes8 eight (with AVX2). Each lane does the
// float operations of one child, so a child is entered, and where, whichever F tests it.
//
// Along the ray, child coordinate q on axis a lies at (origin + q * scale - org) * inv_dir, which
// is q * step + offset with step = scale * inv_dir and offset = (origin - org) * inv_dir, per ray
// and node (Ylitie, Karras and Laine 2017). So a child costs one fused multiply-add per plane,
// and the decode (decode.h) is folded into the two constants. Their roundings differ from the
// decoded box's, so the near distances are taken `slack` lower and the far ones `slack` higher.
// To first order in u = 2^-24, the distance computed this way lies within
//   u * (3 * 255 * |step| + 6 * |offset| + |org * inv_dir|) + 2u * slack
// of the exact distance to the decoded plane (spec/qbvh16.md 8.6b derives it), and slack is
// 2^-20 = 16u times (255 |step| + |offset| + |org * inv_dir|), plus 2^-120 for what underflow
// can lose: more than the bound, its own rounding included. So the test is conservative: it
// enters every child whose decoded box the ray passes through within [tmin, cull], and no later
// than the ray enters it. A bound that overflows makes the axis's distances infinite or NaN,
// which the comparisons below ignore (greater_of and less_of keep the interval for a NaN): that
// axis then culls nothing, which stays conservative. A ray with a zero direction component (an
// infinite inv_dir) takes the decoded boxes' test instead (enter_children_decoded), which
// handles it exactly. The child boxes entered may differ from the decoded test's by boxes that
// the ray only grazes within the slacks, and the entry distances by rounding; neither changes a
// hit (WideTraversal says why).
constexpr float kWideSlabSlack = 0x1.0p-20f;
constexpr float kWideSlabSlackFloor = 0x1.0p-120f;

// Bytes c, c + 1, ... of an axis's eight child coordinates `bytes` (slot j in byte j).
QBVH16_HD float lane_from_bytes(uint64_t bytes, int c, float) { return static_cast<float>(uint32_t(bytes >> (8 * c)) & 0xFFu); }
QBVH16_HD uint32_t lane_bits(bool m) { return m ? 1u : 0u; }
QBVH16_HD void lane_store(float v, float* out) { *out = v; }
// a * b + c rounded once, as the numerical rules allow where asked for by name: fmaf on both
// sides (one FFMA on the GPU); the lane types call it lane by lane (the CPU runs the folded
// test only in its tests, see children_entered).
QBVH16_HD float lane_fma(float a, float b, float c) {
#if defined(__CUDA_ARCH__)
  return __fmaf_rn(a, b, c);
#else
  return std::fma(a, b, c);
#endif
}
#if !defined(__CUDACC__)
template <class L>
L lane_fma(L a, L b, L c) {
  float x[L::kLanes], y[L::kLanes], z[L::kLanes];
  a.store(x);
  b.store(y);
  c.store(z);
  for (int j = 0; j < L::kLanes; ++j) x[j] = std::fma(x[j], y[j], z[j]);
  return L::load(x);
}
#endif
#if !defined(__CUDACC__)
inline Lanes4 lane_from_bytes(uint64_t bytes, int c, Lanes4) { return Lanes4::from_u8(uint32_t(bytes >> (8 * c))); }
inline uint32_t lane_bits(Mask4 m) { return uint32_t(m.bits()); }
inline void lane_store(Lanes4 v, float* out) { v.store(out); }
#endif
#if defined(__AVX2__) && !defined(__CUDACC__)
inline Lanes8 lane_from_bytes(uint64_t bytes, int, Lanes8) { return Lanes8::from_u8(bytes); }
inline uint32_t lane_bits(Mask8 m) { return uint32_t(m.bits()); }
inline void lane_store(Lanes8 v, float* out) { v.store(out); }
#endif

// Where a ray meets one axis's child planes of a node: at q * step + near_offset (the near
// plane of each child) and q * step + far_offset (the far one), q being the child's coordinate
// in near_bytes and far_bytes.
struct WideAxisSlabs {
  float step, near_offset, far_offset;
  uint64_t near_bytes, far_bytes;
};

QBVH16_HD WideAxisSlabs wide_axis_slabs(const WideNodeQ8& n, const RayPrecomp& r, int a) {
  const float inv = r.inv_dir[a];
  const float step = wide_scale(n.exponent[a]) * inv;
  const float offset = (n.origin[a] - r.org[a]) * inv;
  const float bound = 255.0f * abs_float(step) + abs_float(offset) + abs_float(r.org[a] * inv);
  const float slack = bound * kWideSlabSlack + kWideSlabSlackFloor;
  uint64_t lo, hi;
  memcpy(&lo, n.lo[a], sizeof lo);
  memcpy(&hi, n.hi[a], sizeof hi);
  const bool forward = !(inv < 0.0f);  // the ray meets a child's lo plane first
  return WideAxisSlabs{step, offset - slack, offset + slack, forward ? lo : hi, forward ? hi : lo};
}

// The occupied slots of node n (bit c): its inner children and its leaf slots with quads.
// By word: a byte's high bit is set in ((w & 0x7F..) + 0x7F..) | w exactly when the byte is not
// zero, and the multiply gathers the four high bits of a word, lowest byte first, into its top
// nibble (no two partial products meet, so nothing carries into it).
QBVH16_HD uint32_t nonzero_bytes(uint32_t w) {
  const uint32_t high = ((((w & 0x7F7F7F7Fu) + 0x7F7F7F7Fu) | w) >> 7) & 0x01010101u;
  return (high * 0x10204080u) >> 28;
}
QBVH16_HD uint32_t occupied_slots(const WideNodeQ8& n) {
  uint32_t meta[2];
  memcpy(meta, n.leaf_meta, sizeof meta);  // little-endian: slot c in byte c
  return uint32_t(n.inner_mask) | nonzero_bytes(meta[0]) | nonzero_bytes(meta[1]) << 4;
}

// The slots of node n whose boxes the ray enters before `cull`, as enter_children_folded, by the
// slab test of intersect.h on each child's decoded box (decode.h): the CPU form's test, and the
// folded test's for a ray with a zero direction component, where inv_dir's infinities meet the
// planes' differences from the origin (exactly handled there) rather than the folded constants.
template <class F, int kLanes>
QBVH16_HD uint32_t enter_children_decoded(const WideNodeQ8& n, const RayPrecomp& r, float cull, float t_entry[kWideNodeWidth]) {
  uint64_t lo_bytes[3], hi_bytes[3];
  for (int a = 0; a < 3; ++a) {
    memcpy(&lo_bytes[a], n.lo[a], sizeof lo_bytes[a]);
    memcpy(&hi_bytes[a], n.hi[a], sizeof hi_bytes[a]);
  }
  uint32_t entered = 0;
  QBVH16_UNROLL
  for (int c = 0; c < int(kWideNodeWidth); c += kLanes) {
    F lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      const F origin(n.origin[a]), scale(wide_scale(n.exponent[a]));
      lo[a] = decode_box_coordinate<F>(origin, scale, lane_from_bytes(lo_bytes[a], c, F()));
      hi[a] = decode_box_coordinate<F>(origin, scale, lane_from_bytes(hi_bytes[a], c, F()));
    }
    F t;
    entered |= lane_bits(intersect_boxes<F>(r, lo, hi, cull, &t)) << c;
    lane_store(t, t_entry + c);
  }
  return entered & occupied_slots(n);
}

// The slots of node n whose boxes the ray enters before `cull` (bit c), with where it enters
// them (t_entry[c]; unset for the others), by the folded constants.
template <class F, int kLanes>
QBVH16_HD uint32_t enter_children_folded(const WideNodeQ8& n, const RayPrecomp& r, float cull, float t_entry[kWideNodeWidth]) {
  if (!(abs_float(r.inv_dir[0]) < kInfinity && abs_float(r.inv_dir[1]) < kInfinity && abs_float(r.inv_dir[2]) < kInfinity))
    return enter_children_decoded<F, kLanes>(n, r, cull, t_entry);
  const WideAxisSlabs axis[3] = {wide_axis_slabs(n, r, 0), wide_axis_slabs(n, r, 1), wide_axis_slabs(n, r, 2)};
  uint32_t entered = 0;
  QBVH16_UNROLL
  for (int c = 0; c < int(kWideNodeWidth); c += kLanes) {
    F t0 = F(r.tmin);
    F t1 = F(cull);
    for (int a = 0; a < 3; ++a) {
      const F step = F(axis[a].step);
      const F t_near = lane_fma(lane_from_bytes(axis[a].near_bytes, c, F()), step, F(axis[a].near_offset));
      const F t_far = lane_fma(lane_from_bytes(axis[a].far_bytes, c, F()), step, F(axis[a].far_offset));
      t0 = greater_of(t_near, t0);  // a NaN leaves t0 and t1 as they were (intersect.h)
      t1 = less_of(t_far, t1);
    }
    entered |= lane_bits(t0 <= t1) << c;
    lane_store(t0, t_entry + c);
  }
  return entered & occupied_slots(n);
}

// Which of the two tests a traversal form uses (both conservative, so both give the same hits:
// WideTraversal). The folded constants (kFolded) save the GPU, which tests one child at a time,
// a decode per plane and child: 11-14% more rays a second (bench/gpu). The CPU's lanes test
// eight children a step, where the per-node set-up of the constants measured 6-8% slower than
// the decode (with AVX2 and FMA instructions, a plane one vfmadd: 7-23% slower), so the CPU
// keeps the decoded boxes.
template <bool kFolded>
QBVH16_HD uint32_t children_entered(const WideNodeQ8& n, const RayPrecomp& r, float cull, float t_entry[kWideNodeWidth]) {
#if defined(__AVX2__) && !defined(__CUDACC__)
  using F = Lanes8;
#elif !defined(__CUDACC__)
  using F = Lanes4;
#else
  using F = float;
#endif
  constexpr int kLanes = sizeof(F) / sizeof(float);
  if constexpr (kFolded)
    return enter_children_folded<F, kLanes>(n, r, cull, t_entry);
  else
    return enter_children_decoded<F, kLanes>(n, r, cull, t_entry);
}

// Pending wide nodes: a node pushes at most kWideNodeWidth - 1 and the tree is at most
// kMaxTreeDepth deep.
constexpr int kWideStackSize = int(kWideNodeWidth - 1) * int(kMaxTreeDepth) + 1;

// t[c] for a run-time slot c: on the GPU by selection over the constant slots, which keeps t
// in registers where indexing would move it to local memory (as component() in intersect.h).
QBVH16_HD float slot_value(const float t[kWideNodeWidth], int c) {
#if defined(__CUDA_ARCH__)
  float v = t[0];
  QBVH16_UNROLL
  for (int k = 1; k < int(kWideNodeWidth); ++k) v = c == k ? t[k] : v;
  return v;
#else
  return t[c];
#endif
}

// The slot of `slots` (!= 0) to take last: the farthest (a tie: the higher slot), or the
// highest slot in slot order (an any-hit query). Taking it out until one slot is left orders a
// node's children as a stable sort by entry distance would, without the sort's memory.
QBVH16_HD int last_slot(uint32_t slots, const float t[kWideNodeWidth], bool in_slot_order) {
  int best = 31 - highest_zeros(slots);
  if (in_slot_order) return best;
  float best_t = slot_value(t, best);
#if !defined(__CUDA_ARCH__)
  // The CPU: two slots (the usual case) by one comparison. (The GPU's timings are of the loop.)
  if ((slots & (slots - 1u)) == 1u << best) {
    const int low = lowest_bit(slots);
    return t[low] > best_t ? low : best;
  }
#endif
  QBVH16_UNROLL
  for (int k = 0; k < int(kWideNodeWidth); ++k) {
    const bool farther = ((slots >> k) & 1u) && t[k] > best_t;
    best = farther ? k : best;
    best_t = farther ? t[k] : best_t;
  }
  return best;
}

// The vote of a traversal that runs alone (the CPU): whether any thread of its group still
// needs leaf work is whether it does (WideTraversal::advance).
struct SoleThread {
  QBVH16_HD bool operator()(bool need) const { return need; }
  // Whether at least `threads` threads of the group have x: for a group of one, whether it does.
  QBVH16_HD bool at_least(bool x, int) const { return x; }
};

// How long the step form's phases last in a warp. A round's node steps go on while at least
// kWideNodeRoundThreads of the group's threads still need a node (after its first step, which
// any one thread's need takes), its quad steps while at least kWideQuadRoundThreads threads
// still have quads; the threads left over finish theirs in later rounds. Phases that last
// until the group's last thread is done leave the rest of a warp idle behind one ray's long
// walk to its next leaves, or behind one long leaf (a node's leaf slots hold up to 8 x 255
// quads, three a slot on average, and a ray enters anywhere from one slot to eight). Eight and
// eight (of 32) against one and one, on an H200 (bench/gpu/h200-2026-12-25-rounds.md):
// diffuse rays 1.19x (armadillo) and 1.10x (elephant, 5.7M), shadow 1.06x and 1.10x, camera
// 0.99x and 1.20x; thresholds of 4 or 16 measured within the run's noise of eight.
constexpr int kWideNodeRoundThreads = 8;
constexpr int kWideQuadRoundThreads = 8;

// Whether a traversal tests a node's leaves in the step that visits the node (the CPU), or one
// quad a step after it (kLeafSteps: the GPU). Either form gives the same hits.
#if defined(__CUDACC__)
constexpr bool kWideLeafSteps = true;
#else
constexpr bool kWideLeafSteps = false;
#endif

// The traversal of one ray through a wide tree, with the interface of Traversal so that the
// CUDA kernel schedules either. Per node: the children entered; their leaves intersected (an
// any-hit query stops at the first hit); their inner nodes pushed, the nearest visited next
// (without going through the stack). The orders:
// - an any-hit query (spec/qbvh16.md 8.6b): leaves in slot order, each leaf's quads in order,
//   all of a node's leaves before its inner children, which are visited in slot order. Both
//   forms keep it, so the first hit found is the same.
// - a closest-hit query: inner children nearest first (a tie: the lower slot), leaves in slot
//   order. The closest hit does not depend on the order (a box is skipped only when it starts
//   beyond the best hit's cull distance), so both forms return the same hit.
// - the box tests: the CPU form tests the decoded boxes, the step form the folded constants
//   (children_entered). Both are conservative: each enters every box that the ray passes
//   through within [tmin, cull], at or before its entry distance up to rounding the cull
//   slack covers, so every box holding a hit that can still be taken is entered by both. A box
//   that one test enters and the other does not holds no such hit, and skipping or visiting
//   it changes neither the closest hit nor the any-hit order's first hit.
//
// The CPU form (kLeafSteps = false) visits a node and tests its leaves in one step (advance),
// kQuadLanes quads at a time. The step form suits a GPU: like the pair traversal, a round visits
// nodes until the thread has leaf work and then tests one quad a step, so the threads of a warp
// test their quads together rather than each waiting out the others' leaves (and neither phase
// waits for the warp's last thread: kWideNodeRoundThreads). And a thread that has found its
// leaf work while others of its warp still look for theirs goes on visiting nodes meanwhile
// (speculative traversal, Aila and Laine 2009), until it finds a second node with leaves,
// which waits (`later`) until the first node's leaves are tested: the warp runs those node
// steps anyway, and the thread meets fewer rounds. The quads are still tested in
// the order the nodes were visited, and the nodes are visited in the same order (for a closest
// hit, perhaps more of them, with a cull distance not yet shortened by the waiting leaves), so
// neither query's answer changes. Which threads are still looking is the caller's vote
// (advance's any_needs: SoleThread, or the CUDA kernel's warp vote).
template <class Layout, bool kLeafSteps = kWideLeafSteps>
struct WideTraversal {
  HitRecorder rec;
  RayPrecomp r;
  bool done;
  uint32_t node;  // the node to visit next (the step form: or kInvalidId, then the stack's top)
  float node_t;   // the step form: where the ray enters `node`
  int stack_size;
  // The step form's leaf work: quads [prim, prim_end) of the open leaf slot, then the slots
  // `leaf_slots` of the same node, whose quad counts are `leaf_meta` (WideNodeQ8::leaf_meta).
  typename Layout::LeafState leaf;
  uint32_t prim, prim_end;
  uint32_t leaf_slots;
  uint32_t leaf_meta[2];
  // The step form: a node whose leaf slots `later_slots` the ray entered during the open leaf
  // work (speculation), to test after it; later_slots = 0 when there is none.
  uint32_t later_node, later_slots;

  QBVH16_HD void start(const Ray& ray, bool any_hit) {
    rec = HitRecorder::start(ray, any_hit);
    done = !prepare_ray(ray, &r);
    node = 0;
    node_t = -kInfinity;
    stack_size = 0;
    prim = prim_end = 0;
    leaf_slots = later_slots = 0;
  }

  // A traversal that has no ray: done, with no work (a GPU thread waiting for a ray takes part
  // in its warp's votes through it).
  QBVH16_HD void idle() {
    done = true;
    prim = prim_end = 0;
  }

  // One round. The step form: nodes while enough threads of the group still need leaf work
  // (any_needs(need) is whether any thread's `need` is true, any_needs.at_least(x, k) whether
  // k threads' x are; every thread of the group calls them the same number of times), a thread
  // that has its leaf work visiting more if it has room for them (speculation); then quads, a
  // step each, while enough threads have some (kWideNodeRoundThreads, kWideQuadRoundThreads).
  template <class AnyNeeds = SoleThread>
  QBVH16_HD void advance(const SceneView& s, StackEntry* stack, AnyNeeds any_needs = {}) {
    if constexpr (kLeafSteps) {
      for (bool first = true;; first = false) {
        const bool need = !done && !has_leaf_work();
        // The first step while any thread needs a node (so that every round makes progress:
        // a round whose threads all wait for nodes would otherwise test no quad either), then
        // while enough do.
        if (!(first ? any_needs(need) : any_needs.at_least(need, kWideNodeRoundThreads))) break;
        if (need || (has_leaf_work() && later_slots == 0)) visit_next(s, stack);
      }
      do {
        if (has_leaf_work()) step_quad(s);
      } while (any_needs.at_least(has_leaf_work(), kWideQuadRoundThreads));
    } else {
#if !defined(__CUDACC__)
      visit_node_and_leaves(s, stack);  // the CPU only
#endif
    }
  }

  QBVH16_HD void run(const SceneView& s, StackEntry* stack) {
    while (!done) advance(s, stack);
  }
  static constexpr int kStackSize = kWideStackSize;
  // Whether the CUDA kernel calls advance in every thread of a warp with the warp's vote.
  static constexpr bool kVotes = kLeafSteps;

 private:
#if !defined(__CUDACC__)
  // The CPU form: node `node`, its leaves in slot order, then its inner children. The quads of
  // the leaves entered go to the lanes of the quad test (quad_lanes.h) together, kQuadLanes at
  // a time, across slots, in slot order (the order an any-hit query must meet them in). A slot
  // is skipped when it starts beyond the cull distance at the time it is gathered.
  void visit_node_and_leaves(const SceneView& s, StackEntry* stack) {
    const auto& n = load_record(s.wide_nodes + node);
    if (n.group != kInvalidId) Layout::prefetch_leaf(s, n.group);  // its misses under the box tests
    float t_entry[kWideNodeWidth];
    const uint32_t entered = children_entered<false>(n, r, rec.cull, t_entry);
    uint32_t leaves = entered & ~uint32_t(n.inner_mask);
    if (leaves != 0) {
      const typename Layout::LeafState l = Layout::open_leaf(s, n.group);
      uint32_t batch[kQuadLanes];
      int count = 0;
      do {
        // Slot order: the slots go to the lanes together, gathered before any is tested, so
        // nearest first would cull nothing more (and the closest hit does not depend on it).
        const int c = lowest_bit(leaves);
        leaves &= leaves - 1u;
        if (t_entry[c] > rec.cull) continue;
        const uint32_t first = l.begin + wide_leaf_offset(n, uint32_t(c));
        for (uint32_t q = first; q < first + n.leaf_meta[c]; ++q) {
          batch[count++] = q;
          if (count < kQuadLanes) continue;
          count = 0;
          if (Layout::intersect_primitive_list(s, l, batch, kQuadLanes, r, rec)) {  // any-hit: the answer
            done = true;
            return;
          }
        }
      } while (leaves != 0);
      if (count != 0 && Layout::intersect_primitive_list(s, l, batch, count, r, rec)) {
        done = true;
        return;
      }
    }
    if (!push_inner(s, n, entered, t_entry, stack)) done = !pop_reachable(stack, stack_size, rec.cull, &node);
  }
#endif

  // Pushes the inner children of n entered before the cull distance, the farthest first, and
  // makes the nearest the next node (with its entry distance); false if there is none.
  QBVH16_HD bool push_inner(const SceneView& s, const WideNodeQ8& n, uint32_t entered,
                            const float t_entry[kWideNodeWidth], StackEntry* stack) {
    const bool in_slot_order = rec.any_hit;
    uint32_t inner = entered & uint32_t(n.inner_mask);
    while (inner != 0) {
      const bool nearest = (inner & (inner - 1)) == 0;
      const int c = nearest ? lowest_bit(inner) : last_slot(inner, t_entry, in_slot_order);
      inner &= ~(1u << c);
      const float t = slot_value(t_entry, c);
      if (t > rec.cull) continue;
      const uint32_t child = wide_inner_child(n, uint32_t(c));
      if (nearest) {
        node = child;
        node_t = t;
        return true;
      }
      prefetch(s.wide_nodes + child);  // the CPU: fetch it now (one node is 80 bytes)
      prefetch(reinterpret_cast<const char*>(s.wide_nodes + child) + 64);
      stack[stack_size++] = StackEntry{child, t};
    }
    return false;
  }

  // The step form: the next node (`node`, or the stack's nearest still reachable) visited; with
  // none left, the ray is done unless it has leaf work.
  QBVH16_HD void visit_next(const SceneView& s, StackEntry* stack) {
    if (!(node != kInvalidId && node_t <= rec.cull) && !pop_reachable(stack, stack_size, rec.cull, &node)) {
      node = kInvalidId;
      done = !has_leaf_work();
      return;
    }
    visit_node(s, stack);
  }

  // The step form: node `node`'s inner children pushed (the nearest next), its leaves opened,
  // or kept for later while other leaf work is open.
  QBVH16_HD void visit_node(const SceneView& s, StackEntry* stack) {
    const uint32_t visited = node;
    const auto& n = load_record(s.wide_nodes + visited);
    float t_entry[kWideNodeWidth];
    const uint32_t entered = children_entered<true>(n, r, rec.cull, t_entry);
    if (!push_inner(s, n, entered, t_entry, stack)) node = kInvalidId;
    const uint32_t slots = entered & ~uint32_t(n.inner_mask);
    if (slots == 0) return;
    if (has_leaf_work()) {
      later_node = visited;
      later_slots = slots;
      return;
    }
    open_leaves(s, n, slots);
  }

  // Leaf slots `slots` of node n become the leaf work, the lowest open.
  QBVH16_HD void open_leaves(const SceneView& s, const WideNodeQ8& n, uint32_t slots) {
    leaf_slots = slots;
    leaf = Layout::open_leaf(s, n.group);
    memcpy(leaf_meta, n.leaf_meta, sizeof leaf_meta);
    open_slot();
  }

  QBVH16_HD bool has_leaf_work() const { return prim < prim_end; }

  // Quad count of leaf slot c of the open node.
  QBVH16_HD uint32_t open_slot_count(uint32_t c) const {
    const uint32_t word = c < 4 ? leaf_meta[0] : leaf_meta[1];
    return (word >> (8 * (c & 3u))) & 0xFFu;  // little-endian bytes
  }

  // The lowest slot of leaf_slots becomes the open one.
  QBVH16_HD void open_slot() {
    const uint32_t c = uint32_t(lowest_bit(leaf_slots));
    leaf_slots &= leaf_slots - 1;
    uint32_t offset = 0;
    QBVH16_UNROLL
    for (uint32_t k = 0; k < kWideNodeWidth; ++k) offset += k < c ? open_slot_count(k) : 0u;
    prim = leaf.begin + offset;
    prim_end = prim + open_slot_count(c);
  }

  // One quad of the open slot; after its last, the node's next leaf slot, or the leaves kept
  // for later.
  QBVH16_HD void step_quad(const SceneView& s) {
    if (Layout::intersect_primitive(s, leaf, prim, r, rec)) {  // any-hit: the answer
      prim = prim_end;
      done = true;
      return;
    }
    if (++prim < prim_end) return;
    if (leaf_slots != 0) {
      open_slot();
    } else if (later_slots != 0) {
      open_leaves(s, load_record(s.wide_nodes + later_node), later_slots);
      later_slots = 0;
    }
  }
};

}  // namespace qbvh16
