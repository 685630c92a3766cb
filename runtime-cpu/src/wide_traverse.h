// wide_traverse.h - the CPU runtime's closest-hit traversal of the four-wide view (wide_bvh.h).
//
// Four boxes per step, tested by the one slab test written for both runtimes (intersect.h),
// instantiated on four lanes; leaves are intersected by the kernel's intersect_leaf (traverse.h),
// the code the binary traversal runs on both runtimes. Children hit
// are taken nearest first: leaves at once, inner nodes onto the stack. Boxes are culled against
// the best hit exactly as in the binary traversal (cull_distance), so the result is the closest
// hit of spec/qbvh16.md 8.4, the same bits as trace_with. CPU only.
#pragma once

#include <cstdint>
#include <type_traits>

#include "qbvh16/detail/lanes4.h"
#include "qbvh16/detail/traverse.h"
#include "qbvh16/detail/wide_bvh.h"

namespace qbvh16 {

// The four children's boxes of a node, decoded: the 16-bit grid coordinates as decode_box does,
// lane by lane; float boxes as stored.
inline void load_wide_boxes(const SceneView& s, const WideNodeQ16& node, Lanes4 lo[3], Lanes4 hi[3]) {
  const Lanes4 step(s.grid_step);
  for (int a = 0; a < 3; ++a) {
    const Lanes4 origin(s.grid_origin[a]);
    lo[a] = decode_box_coordinate<Lanes4>(origin, step, Lanes4::from_u16(node.lo[a]));
    hi[a] = decode_box_coordinate<Lanes4>(origin, step, Lanes4::from_u16(node.hi[a]));
  }
}

inline void load_wide_boxes(const SceneView&, const WideNodeF32& node, Lanes4 lo[3], Lanes4 hi[3]) {
  for (int a = 0; a < 3; ++a) {
    lo[a] = Lanes4::load(node.lo[a]);
    hi[a] = Lanes4::load(node.hi[a]);
  }
}

template <class Layout, class Node>
Hit trace_wide_layout(const SceneView& s, const Node* nodes, const Ray& ray) {
  HitRecorder rec = HitRecorder::start(ray, false);
  RayPrecomp r;
  if (!prepare_ray(ray, &r)) return rec.best;
  const Lanes4 org[3] = {Lanes4(r.org[0]), Lanes4(r.org[1]), Lanes4(r.org[2])};
  const Lanes4 inv_dir[3] = {Lanes4(r.inv_dir[0]), Lanes4(r.inv_dir[1]), Lanes4(r.inv_dir[2])};
  const Lanes4 tmin(r.tmin);

  struct PendingNode {
    uint32_t node;
    float t_entry;
  };
  // A node pushes at most three children and the tree is at most kMaxTreeDepth deep.
  PendingNode stack[3 * kMaxTreeDepth + 1];
  int stack_size = 0;
  uint32_t node_index = 0;
  // The nearest pending subtree that can still hold a hit, into node_index; false if none.
  auto pop = [&]() {
    while (stack_size > 0) {
      const PendingNode e = stack[--stack_size];
      if (e.t_entry <= rec.cull) {
        node_index = e.node;
        return true;
      }
    }
    return false;
  };
  for (;;) {
    const Node& node = nodes[node_index];
    Lanes4 lo[3], hi[3];
    load_wide_boxes(s, node, lo, hi);
    Lanes4 entry4;
    int hit = intersect_slabs<Lanes4>(org, inv_dir, tmin, lo, hi, Lanes4(rec.cull), &entry4).bits();
    hit &= ~empty_lanes(node.child);
    float t_entry[4];
    entry4.store(t_entry);
    if (hit == 0) {
      if (!pop()) return rec.best;
      continue;
    }
    if ((hit & (hit - 1)) == 0) {  // one child entered, the most common case: no ordering
      const int i = (hit & 1) ? 0 : (hit & 2) ? 1 : (hit & 4) ? 2 : 3;
      if (!(node.child[i] & kLeafBit)) {
        node_index = node.child[i];
        continue;
      }
      intersect_leaf<Layout>(s, node.child[i] & kNodeIndexMask, r, rec);
      if (!pop()) return rec.best;
      continue;
    }

    // The children hit, nearest first (on a tie, the lower lane).
    int order[4];
    int count = 0;
    for (int i = 0; i < 4; ++i) {
      if (!(hit & (1 << i))) continue;
      int k = count++;
      for (; k > 0 && t_entry[i] < t_entry[order[k - 1]]; --k) order[k] = order[k - 1];
      order[k] = i;
    }
    // Leaves at once, nearest first; each only while the cull distance has not passed it.
    for (int k = 0; k < count; ++k) {
      const int i = order[k];
      if (!(node.child[i] & kLeafBit) || t_entry[i] > rec.cull) continue;
      intersect_leaf<Layout>(s, node.child[i] & kNodeIndexMask, r, rec);
    }
    // Inner children: the nearest is visited next, the others wait on the stack, farther below.
    int next = -1;
    for (int k = count - 1; k >= 0; --k) {
      const int i = order[k];
      if ((node.child[i] & kLeafBit) || t_entry[i] > rec.cull) continue;
      prefetch(nodes + node.child[i]);
      if (next >= 0) stack[stack_size++] = {node.child[next], t_entry[next]};
      next = i;
    }
    if (next >= 0) {
      node_index = node.child[next];
      continue;
    }
    if (!pop()) return rec.best;
  }
}

// Closest hit of a world-space ray through the wide view, moved into the scene's frame and back
// as trace() does.
inline Hit trace_wide(const SceneView& s, const WideBvh& wide, const Ray& ray) {
  const Ray local = ray_to_local(s, ray);
  const Hit hit = with_layout(s, [&](auto layout) {
    using Layout = decltype(layout);
    if constexpr (std::is_same_v<Layout, FloatLayout>)
      return trace_wide_layout<Layout>(s, wide.f32.data(), local);
    else
      return trace_wide_layout<Layout>(s, wide.q16.data(), local);
  });
  return hit_to_world(s, ray, hit);
}

}  // namespace qbvh16
