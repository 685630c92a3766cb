// traverse.h - closest-hit and any-hit queries of a qbvh16 file, for the CPU and CUDA runtimes:
// the entry points (trace, trace_local, trace_with) over the traversal of the file's tree, pairs
// (pair_traversal.h) or wide nodes (wide_traversal.h), in each mode's layout (layouts.h).
//
// One stack-based walk per tree serves the three layouts and both queries. The result of a
// closest-hit query does not depend on the visiting order: a hit replaces the best one only if
// it is nearer, or equally near with a smaller id, and a box is skipped only when it starts
// beyond the best hit plus a slack (kCullSlack) larger than the rounding of the distances.
#pragma once

#include "qbvh16/detail/pair_traversal.h"
#include "qbvh16/detail/scene_frame.h"
#include "qbvh16/detail/wide_traversal.h"

namespace qbvh16 {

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

// For with_traversal: the layout with_layout chose, passed on as its pair traversal (a named
// functor, not a lambda, so that nvcc's execution-space check can be lifted as for f itself).
template <class F>
struct PairTraversalOf {
  F& f;
#if defined(__CUDACC__)
#pragma nv_exec_check_disable
#endif
  template <class Layout>
  QBVH16_HD auto operator()(Layout) const {
    return f(TraversalKind<Traversal<Layout>>{});
  }
};

#if defined(__CUDACC__)
#pragma nv_exec_check_disable
#endif
template <class F>
QBVH16_HD auto with_traversal(const SceneView& s, F&& f) {
  if (s.cluster_headers) return f(TraversalKind<WideTraversal<ClusterLayout>>{});  // wide nodes only
  if (s.wide_nodes) return f(TraversalKind<WideTraversal<WatertightLayout>>{});  // watertight only
  return with_layout(s, PairTraversalOf<F>{f});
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
// of a world-space ray. An instanced scene's view (1.5) holds only its instance tree, whose
// leaves are instances, not primitives: it is traced by trace_instances (instance_traversal.h,
// from an InstancedView), and here it is a miss rather than a walk into leaves it does not have.
QBVH16_HD Hit trace(const SceneView& s, const Ray& ray, bool any_hit) {
  if (s.instanced) return Hit{kInfinity, 0.0f, 0.0f, kInvalidId};
  return with_traversal(s, [&](auto kind) { return trace_world<typename decltype(kind)::type>(s, ray, any_hit); });
}

}  // namespace qbvh16
