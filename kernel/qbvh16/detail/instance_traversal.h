// instance_traversal.h - the two-level query of an instanced scene (format 1.5), for the CPU and
// CUDA runtimes: the float tree over the instances' world boxes, and at each instance it
// enters, the one-level query of its object (traverse.h) on the ray moved by instance_ray.
//
// Closest hit: the smallest (t, instance, prim). An object is traced with the ray's tmax cut to
// the best hit so far, inclusive (intersect_sheared accepts t == tmax), so an equally near hit
// of an instance with a smaller index still replaces the best one, and boxes are culled with
// the one-level traversal's slack (kCullSlack): the answer does not depend on the order in which
// instances are visited. Any hit: the first hit of the first instance that has one, instances
// taken in slot order (the reference order, as in one level).
#pragma once

#include <cstdint>

#include "qbvh16/detail/instance_transform.h"
#include "qbvh16/detail/scene_view.h"
#include "qbvh16/detail/traverse.h"

namespace qbvh16 {

// Whether hit h of instance i is better than the best so far: nearer, or as near with a
// smaller instance index (one instance's own ties are settled by its object's traversal).
QBVH16_HD bool better_instance_hit(const Hit& h, uint32_t i, const InstanceHit& best) {
  return h.t < best.t || (h.t == best.t && i < best.instance);
}

// Instance i's object traced with `world` moved into it; true if it holds the answer of an
// any-hit query. tmax: the best hit's distance so far, the ray's tmax before one.
QBVH16_HD bool trace_instance(const InstancedView& s, uint32_t i, const Ray& world, bool any_hit, float* tmax,
                              InstanceHit* best) {
  const InstanceRecord& inst = s.instances[i];
  Ray local = instance_ray(inst, world);
  local.tmax = *tmax;
  const Hit h = trace(s.objects[inst.object], local, any_hit);
  if (h.prim == kInvalidId || !better_instance_hit(h, i, *best)) return false;
  *best = InstanceHit{h.t, h.u, h.v, h.prim, i};
  *tmax = h.t;
  return any_hit;
}

// Closest hit (any_hit = false) or the first hit in the reference order (any_hit = true) of a
// world-space ray in an instanced scene.
QBVH16_HD InstanceHit trace_instances(const InstancedView& s, const Ray& ray, bool any_hit) {
  InstanceHit best{kInfinity, 0.0f, 0.0f, kInvalidId, kInvalidId};
  RayPrecomp r;
  if (!prepare_ray(ray, &r)) return best;
  float tmax = ray.tmax;
  StackEntry stack[kMaxTreeDepth];  // a pair pushes at most one entry: the tree's depth bounds it
  int stack_size = 0;
  uint32_t pair = 0;
  for (;;) {
    const NodePairF32& p = s.pairs[pair];
    bool hit[2];
    float t_entry[2] = {0.0f, 0.0f};
    QBVH16_UNROLL
    for (int c = 0; c < 2; ++c)
      hit[c] = p.info[c] != kEmptyNode && intersect_box(r, p.box[c].lo, p.box[c].hi, cull_distance(tmax), &t_entry[c]);
    // Slot 1 first if only it was entered, or (closest hit) if it is entered nearer.
    const int first = hit[1] && (!hit[0] || (!any_hit && t_entry[1] < t_entry[0])) ? 1 : 0;
    NodeInfo inner[2] = {kEmptyNode, kEmptyNode};
    float inner_t[2] = {0.0f, 0.0f};
    int inner_count = 0;
    for (int k = 0; k < 2; ++k) {
      const int c = k == 0 ? first : 1 - first;
      if (!hit[c] || t_entry[c] > cull_distance(tmax)) continue;
      if (p.info[c] & kLeafBit) {
        if (trace_instance(s, p.info[c] & kNodeIndexMask, ray, any_hit, &tmax, &best)) return best;
      } else {
        inner[inner_count] = p.info[c];
        inner_t[inner_count++] = t_entry[c];
      }
    }
    // The nearer inner child next (a tie or an any-hit query: the first in slot order), the
    // other onto the stack; else the nearest pending subtree still in reach.
    if (inner_count == 2) {
      const int next = inner_t[1] < inner_t[0] && !any_hit ? 1 : 0;
      stack[stack_size++] = StackEntry{inner[1 - next], inner_t[1 - next]};
      pair = inner[next];
    } else if (inner_count == 1) {
      pair = inner[0];
    } else if (!pop_reachable(stack, stack_size, cull_distance(tmax), &pair)) {
      return best;
    }
  }
}

}  // namespace qbvh16
