// wide_traversal.h - the traversal of wide nodes (format 1.3, spec/qbvh16.md 8.6b), closest
// and any hit, for the CPU (a node's children in SSE2 lanes) and CUDA (one by one).
#pragma once

#include <cstdint>

#include "qbvh16/detail/layouts.h"

namespace qbvh16 {

// The index of the lowest set bit of x != 0.
QBVH16_HD int lowest_bit(uint32_t x) {
#if defined(__CUDA_ARCH__)
  return __ffs(int(x)) - 1;
#else
  return __builtin_ctz(x);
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
// at the first hit); their inner nodes pushed in the reverse order, so the first is visited
// next. Closest hits do not depend on the order (a box is skipped only when it starts beyond
// the best hit's cull distance).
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
    // Inner nodes, the last of that order pushed first.
    for (int k = count - 1; k >= 0; --k) {
      const int c = order[k];
      if (!((n.inner_mask >> c) & 1u) || t_entry[c] > rec.cull) continue;
      const uint32_t child = wide_inner_child(n, uint32_t(c));
      prefetch_range(s.wide_nodes + child, s.wide_nodes + child + 1);  // the CPU: fetch it now
      stack[stack_size++] = StackEntry{child, t_entry[c]};
    }
    done = !pop_reachable(stack, stack_size, rec.cull, &node);
  }

  QBVH16_HD void run(const SceneView& s, StackEntry* stack) {
    while (!done) advance(s, stack);
  }
  static constexpr int kStackSize = kWideStackSize;
};

}  // namespace qbvh16
