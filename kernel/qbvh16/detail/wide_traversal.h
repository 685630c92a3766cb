// wide_traversal.h - the traversal of wide nodes (format 1.3, spec/qbvh16.md 8.6b), closest
// and any hit, for the CPU (a node's children in SSE2 lanes) and CUDA (one by one).
#pragma once

#include <cstdint>

#include "qbvh16/detail/layouts.h"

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

// leaf_meta[c] (a leaf slot's quad count) for a run-time slot c: the GPU selects among the
// node's words, which stay in registers.
QBVH16_HD uint32_t slot_meta(const WideNodeQ8& n, int c) {
#if defined(__CUDA_ARCH__)
  uint32_t v = n.leaf_meta[0];
  QBVH16_UNROLL
  for (int k = 1; k < int(kWideNodeWidth); ++k) v = c == k ? n.leaf_meta[k] : v;
  return v;
#else
  return n.leaf_meta[c];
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
    entered |= lane_bits(intersect_boxes<F>(r, lo, hi, cull, &t)) << c;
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

// The slot of `slots` (!= 0) to take first: the nearest entry (a tie: the lower slot), or, for
// an any-hit query (in_slot_order), the lowest slot. first_slot and last_slot together order a
// node's children as a stable sort by entry distance would, without the sort's memory.
QBVH16_HD int first_slot(uint32_t slots, const float t[kWideNodeWidth], bool in_slot_order) {
  int best = lowest_bit(slots);
  if (in_slot_order) return best;
  float best_t = slot_value(t, best);
  QBVH16_UNROLL
  for (int k = 0; k < int(kWideNodeWidth); ++k) {
    const bool nearer = ((slots >> k) & 1u) && t[k] < best_t;
    best = nearer ? k : best;
    best_t = nearer ? t[k] : best_t;
  }
  return best;
}

// The slot of `slots` (!= 0) to take last: the farthest (a tie: the higher slot), or the
// highest slot in slot order.
QBVH16_HD int last_slot(uint32_t slots, const float t[kWideNodeWidth], bool in_slot_order) {
  int best = 31 - highest_zeros(slots);
  if (in_slot_order) return best;
  float best_t = slot_value(t, best);
  QBVH16_UNROLL
  for (int k = 0; k < int(kWideNodeWidth); ++k) {
    const bool farther = ((slots >> k) & 1u) && t[k] > best_t;
    best = farther ? k : best;
    best_t = farther ? t[k] : best_t;
  }
  return best;
}

// The traversal of one ray through a wide tree, one node a step (advance), with the interface
// of Traversal so that the CUDA kernel schedules either. Per node: the children entered, in
// order of entry distance (a tie: the lower slot; an any-hit query: slot order); their leaves
// intersected in that order while the cull distance has not passed them (an any-hit query stops
// at the first hit); their inner nodes pushed in the reverse order, the first visited next
// (without going through the stack). Closest hits do not depend on the order (a box is skipped
// only when it starts beyond the best hit's cull distance).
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
    const auto& n = load_record(s.wide_nodes + node);
    float t_entry[kWideNodeWidth];
    const uint32_t entered = children_entered(n, r, rec.cull, t_entry);
    const bool in_slot_order = rec.any_hit;  // spec/qbvh16.md 8.6b: any hit ends the query
    // Leaves, nearest first.
    uint32_t leaves = entered & ~uint32_t(n.inner_mask);
    if (leaves != 0) {
      const typename Layout::LeafState leaf = Layout::open_leaf(s, n.group);
      do {
        const int c = first_slot(leaves, t_entry, in_slot_order);
        leaves &= ~(1u << c);
        if (slot_value(t_entry, c) > rec.cull) continue;
        const uint32_t first = leaf.begin + wide_leaf_offset(n, uint32_t(c));
        if (Layout::intersect_primitives(s, leaf, first, first + slot_meta(n, c), r, rec)) {  // any-hit: the answer
          done = true;
          return;
        }
      } while (leaves != 0);
    }
    // Inner nodes, the farthest pushed first; the nearest is visited next.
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
        return;
      }
      prefetch(s.wide_nodes + child);  // the CPU: fetch it now (one node is 80 bytes)
      prefetch(reinterpret_cast<const char*>(s.wide_nodes + child) + 64);
      stack[stack_size++] = StackEntry{child, t};
    }
    done = !pop_reachable(stack, stack_size, rec.cull, &node);
  }

  QBVH16_HD void run(const SceneView& s, StackEntry* stack) {
    while (!done) advance(s, stack);
  }
  static constexpr int kStackSize = kWideStackSize;
};

}  // namespace qbvh16
